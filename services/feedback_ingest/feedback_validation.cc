#include "services/feedback_ingest/feedback_validation.h"

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "common/api/proto_conversion.h"
#include "common/util/text_normalization.h"

namespace taaco {
namespace {

absl::Status Invalid(absl::string_view field, absl::string_view problem) {
  return absl::InvalidArgumentError(absl::StrCat(field, ": ", problem));
}

// Trims `text` into `out`; fails if empty or too long.
absl::Status CheckText(const std::string& text, absl::string_view field,
                       std::string* out) {
  if (text.size() > kMaxTextBytes) {
    return Invalid(field, absl::StrCat("at most ", kMaxTextBytes,
                                       " bytes, got ", text.size()));
  }
  const absl::string_view trimmed = absl::StripAsciiWhitespace(text);
  if (trimmed.empty()) return Invalid(field, "must not be empty");
  *out = std::string(trimmed);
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
  const Vocabulary extended = WithNewConcepts(vocabulary, request);

  const v1::Task& task = request.task();
  v1::Task* out_task = canonical->mutable_task();
  if (absl::Status s =
          CheckText(task.action(), "task.action", out_task->mutable_action());
      !s.ok()) {
    return s;
  }
  if (absl::Status s = CheckText(task.activity(), "task.activity",
                                 out_task->mutable_activity());
      !s.ok()) {
    return s;
  }
  if (task.objects_size() == 0)
    return Invalid("task.objects", "at least one object");
  if (task.locations_size() == 0) {
    return Invalid("task.locations", "at least one location");
  }
  if (task.objects_size() > kMaxComponentsPerType) {
    return Invalid("task.objects",
                   absl::StrCat("at most ", kMaxComponentsPerType));
  }
  if (task.locations_size() > kMaxComponentsPerType) {
    return Invalid("task.locations",
                   absl::StrCat("at most ", kMaxComponentsPerType));
  }
  for (int i = 0; i < task.objects_size(); ++i) {
    if (absl::Status s =
            CheckText(task.objects(i), absl::StrCat("task.objects[", i, "]"),
                      out_task->mutable_objects(i));
        !s.ok()) {
      return s;
    }
  }
  for (int i = 0; i < task.locations_size(); ++i) {
    if (absl::Status s = CheckText(task.locations(i),
                                   absl::StrCat("task.locations[", i, "]"),
                                   out_task->mutable_locations(i));
        !s.ok()) {
      return s;
    }
  }
  const Task core_task = TaskFromProto(*out_task);

  if (request.preferences_size() == 0) {
    return Invalid("preferences", "at least one preference level");
  }
  if (request.preferences_size() > kMaxPreferenceLevels) {
    return Invalid("preferences",
                   absl::StrCat("at most ", kMaxPreferenceLevels));
  }
  for (int level = 0; level < request.preferences_size(); ++level) {
    const v1::Preference& preference = request.preferences(level);
    v1::Preference* out = canonical->mutable_preferences(level);
    const std::string field = absl::StrCat("preferences[", level, "]");
    if (!AdaptationFromProto(preference.adaptation()).ok()) {
      return Invalid(field + ".adaptation",
                     "must be DO_NOW, DO_LATER, REMIND or NO_ACTION");
    }
    for (int c = 0; c < preference.conditions_size(); ++c) {
      const std::string condition(
          absl::StripAsciiWhitespace(preference.conditions(c)));
      const int found = extended.StateIndex(condition);
      if (found < 0) {
        return Invalid(
            absl::StrCat(field, ".conditions[", c, "]"),
            absl::StrCat("\"", condition, "\" is not one of the user's ",
                         extended.state_variables.size(), " state variables"));
      }
      out->set_conditions(c, extended.state_variables[found]);
    }
    for (int list = 0; list < 2; ++list) {
      const auto& pairs = list == 0 ? preference.explanations()
                                    : preference.opposing_explanations();
      auto* out_pairs = list == 0 ? out->mutable_explanations()
                                  : out->mutable_opposing_explanations();
      const char* name =
          list == 0 ? ".explanations[" : ".opposing_explanations[";
      if (pairs.size() > kMaxNamedPairs) {
        return Invalid(absl::StrCat(field, name, "]"),
                       absl::StrCat("at most ", kMaxNamedPairs));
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
  return absl::OkStatus();
}

}  // namespace taaco
