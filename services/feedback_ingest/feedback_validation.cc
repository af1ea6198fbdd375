#include "services/feedback_ingest/feedback_validation.h"

#include <algorithm>
#include <optional>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "common/api/limits.h"
#include "common/api/proto_conversion.h"
#include "common/api/request_validation.h"
#include "common/util/text_normalization.h"

namespace taaco {
namespace {

absl::Status Invalid(absl::string_view field, absl::string_view problem) {
  return InvalidField(field, problem);
}

// Trims `text` into `out`; fails if empty or too long.
absl::Status CheckText(const std::string& text, absl::string_view field,
                       std::string* out) {
  if (absl::Status s = ValidateText(text, field); !s.ok()) return s;
  *out = std::string(absl::StripAsciiWhitespace(text));
  return absl::OkStatus();
}

// The vocabulary's spelling of `concept_text` for `type`, or empty.
std::string FindConcept(const Vocabulary& vocabulary, ComponentType type,
                        absl::string_view concept_text) {
  const int index = vocabulary.ConceptIndex(type, concept_text);
  return index < 0 ? "" : vocabulary.ConceptsOf(type)[index];
}

}  // namespace

Vocabulary WithNewConcepts(const Vocabulary& vocabulary,
                           const v1::SubmitFeedbackRequest& request) {
  Vocabulary out = vocabulary;
  for (const v1::ConceptDefinition& definition : request.new_concepts()) {
    absl::StatusOr<ComponentType> type =
        ComponentTypeFromProto(definition.component_type());
    if (!type.ok()) continue;
    const std::string text(
        absl::StripAsciiWhitespace(definition.concept_text()));
    if (text.empty() || !FindConcept(out, *type, text).empty()) continue;
    out.concepts[static_cast<int>(*type)].push_back(text);
  }
  return out;
}

absl::Status ValidateFeedback(const v1::SubmitFeedbackRequest& request,
                              const Vocabulary& vocabulary,
                              v1::SubmitFeedbackRequest* canonical) {
  *canonical = request;
  if (absl::Status s = ValidateId(request.user_id(), "user_id"); !s.ok())
    return s;
  if (absl::Status s =
          ValidateId(request.client_request_id(), "client_request_id");
      !s.ok()) {
    return s;
  }
  // New concepts first: explanations may use them.
  if (request.new_concepts_size() > limits::kNewConceptsPerRequest) {
    return Invalid("new_concepts",
                   absl::StrCat("at most ", limits::kNewConceptsPerRequest,
                                ", got ", request.new_concepts_size()));
  }
  for (int i = 0; i < request.new_concepts_size(); ++i) {
    const v1::ConceptDefinition& definition = request.new_concepts(i);
    const std::string field = absl::StrCat("new_concepts[", i, "]");
    if (!ComponentTypeFromProto(definition.component_type()).ok()) {
      return Invalid(field + ".component_type", "unknown component type");
    }
    if (absl::Status s = CheckText(
            definition.concept_text(), field + ".concept_text",
            canonical->mutable_new_concepts(i)->mutable_concept_text());
        !s.ok()) {
      return s;
    }
  }
  // `vocabulary` is within its limits (every stored one was checked when
  // written, the factory one at start), so only new concepts need a check.
  std::optional<Vocabulary> with_new_concepts;
  if (request.new_concepts_size() > 0) {
    with_new_concepts = WithNewConcepts(vocabulary, request);
    if (absl::Status s = ValidateVocabulary(*with_new_concepts, "new_concepts");
        !s.ok()) {
      return Invalid("new_concepts",
                     absl::StrCat("the user's vocabulary would exceed its "
                                  "limits (",
                                  s.message(), ")"));
    }
  }
  const Vocabulary& extended =
      with_new_concepts.has_value() ? *with_new_concepts : vocabulary;

  const v1::Task& task = request.task();
  if (absl::Status s = ValidateTask(task, "task"); !s.ok()) return s;
  v1::Task* out_task = canonical->mutable_task();
  auto trim = [](std::string* text) {
    *text = std::string(absl::StripAsciiWhitespace(*text));
  };
  trim(out_task->mutable_action());
  trim(out_task->mutable_activity());
  for (std::string& object : *out_task->mutable_objects()) trim(&object);
  for (std::string& location : *out_task->mutable_locations()) {
    trim(&location);
  }
  const Task core_task = TaskFromProto(*out_task);

  if (request.preferences_size() == 0) {
    return Invalid("preferences", "at least one preference level");
  }
  if (request.preferences_size() > limits::kPreferenceLevels) {
    return Invalid("preferences",
                   absl::StrCat("at most ", limits::kPreferenceLevels, ", got ",
                                request.preferences_size()));
  }
  for (int level = 0; level < request.preferences_size(); ++level) {
    const v1::Preference& preference = request.preferences(level);
    v1::Preference* out = canonical->mutable_preferences(level);
    const std::string field = absl::StrCat("preferences[", level, "]");
    if (!AdaptationFromProto(preference.adaptation()).ok()) {
      return Invalid(field + ".adaptation",
                     "must be DO_NOW, DO_LATER, REMIND or NO_ACTION");
    }
    if (preference.conditions_size() > limits::kConditionsPerLevel) {
      return Invalid(field + ".conditions",
                     absl::StrCat("at most ", limits::kConditionsPerLevel,
                                  ", got ", preference.conditions_size()));
    }
    std::vector<int> seen_conditions;
    for (int c = 0; c < preference.conditions_size(); ++c) {
      const std::string condition(
          absl::StripAsciiWhitespace(preference.conditions(c)));
      if (condition.size() > limits::kTextBytes) {
        return Invalid(absl::StrCat(field, ".conditions[", c, "]"),
                       absl::StrCat("at most ", limits::kTextBytes, " bytes"));
      }
      const int found = extended.StateIndex(condition);
      if (found < 0) {
        return Invalid(
            absl::StrCat(field, ".conditions[", c, "]"),
            absl::StrCat("\"", condition, "\" is not one of the user's ",
                         extended.state_variables.size(), " state variables"));
      }
      if (std::find(seen_conditions.begin(), seen_conditions.end(), found) !=
          seen_conditions.end()) {
        return Invalid(absl::StrCat(field, ".conditions[", c, "]"),
                       absl::StrCat("\"", condition, "\" is listed twice"));
      }
      seen_conditions.push_back(found);
      out->set_conditions(c, extended.state_variables[found]);
    }
    for (int list = 0; list < 2; ++list) {
      const auto& pairs = list == 0 ? preference.explanations()
                                    : preference.opposing_explanations();
      auto* out_pairs = list == 0 ? out->mutable_explanations()
                                  : out->mutable_opposing_explanations();
      const absl::string_view name =
          list == 0 ? ".explanations[" : ".opposing_explanations[";
      if (pairs.size() > limits::kExplanationsPerLevel) {
        return Invalid(absl::StrCat(field, name.substr(0, name.size() - 1)),
                       absl::StrCat("at most ", limits::kExplanationsPerLevel,
                                    ", got ", pairs.size()));
      }
      for (int e = 0; e < pairs.size(); ++e) {
        const std::string pair_field = absl::StrCat(field, name, e, "]");
        absl::StatusOr<ComponentType> type =
            ComponentTypeFromProto(pairs[e].component_type());
        if (!type.ok()) {
          return Invalid(pair_field + ".component_type",
                         "unknown component type");
        }
        std::string spelled;
        for (const std::string& item : core_task.Items(*type)) {
          if (NormalizeText(item) == NormalizeText(pairs[e].component()))
            spelled = item;
        }
        if (spelled.empty()) {
          return Invalid(
              pair_field + ".component",
              absl::StrCat("\"", pairs[e].component(), "\" is not a ",
                           ComponentTypeName(*type), " of this task"));
        }
        const std::string concept_text =
            FindConcept(extended, *type, pairs[e].concept_text());
        if (concept_text.empty()) {
          return Invalid(
              pair_field + ".concept_text",
              absl::StrCat("\"", pairs[e].concept_text(),
                           "\" is not in the user's ", ComponentTypeName(*type),
                           " concepts (add it with new_concepts)"));
        }
        (*out_pairs)[e].set_component(spelled);
        (*out_pairs)[e].set_concept_text(concept_text);
      }
    }
  }
  if (const size_t bytes = canonical->ByteSizeLong();
      bytes > limits::kFeedbackBytes) {
    return Invalid("preferences",
                   absl::StrCat("the feedback takes ", bytes,
                                " bytes, at most ", limits::kFeedbackBytes));
  }
  return absl::OkStatus();
}

}  // namespace taaco
