#include "common/api/request_validation.h"

#include <limits>
#include <vector>

#include "absl/functional/function_ref.h"
#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "common/api/proto_conversion.h"
#include "common/util/status_macros.h"
#include "common/util/text_normalization.h"
#include "google/protobuf/util/time_util.h"

namespace taaco {
namespace {

// What is wrong with a text, or empty: kept apart from the field's path,
// which is built only when something is.
std::string TextProblem(absl::string_view text) {
  if (text.size() > limits::kTextBytes) {
    return absl::StrCat("at most ", limits::kTextBytes, " bytes, got ",
                        text.size());
  }
  if (absl::StripAsciiWhitespace(text).empty()) return "must not be empty";
  return "";
}

// A repeated text field's entries: each valid, none twice once normalized.
// `field` builds the list's path, only when an entry is wrong.
template <typename Texts>
absl::Status ValidateDistinctTexts(const Texts& texts,
                                   absl::FunctionRef<std::string()> field,
                                   const char* what) {
  // Few entries (the limits keep them so): pairwise comparison of the
  // normalized forms allocates one small vector and no hash set.
  std::vector<std::string> seen;
  seen.reserve(texts.size());
  int i = 0;
  for (const auto& text : texts) {
    if (const std::string problem = TextProblem(text); !problem.empty()) {
      return InvalidField(absl::StrCat(field(), "[", i, "]"), problem);
    }
    std::string normalized = NormalizeText(text);
    for (const std::string& earlier : seen) {
      if (earlier == normalized) {
        return InvalidField(
            absl::StrCat(field(), "[", i, "]"),
            absl::StrCat("\"", text, "\" is listed twice as ", what));
      }
    }
    seen.push_back(std::move(normalized));
    ++i;
  }
  return absl::OkStatus();
}

absl::Status ValidateItems(
    const google::protobuf::RepeatedPtrField<std::string>& items,
    absl::string_view prefix, const char* name, const char* what) {
  if (items.empty()) {
    return InvalidField(absl::StrCat(prefix, name),
                        absl::StrCat("at least one ", what));
  }
  if (items.size() > limits::kItemsPerComponentType) {
    return InvalidField(absl::StrCat(prefix, name),
                        absl::StrCat("at most ", limits::kItemsPerComponentType,
                                     ", got ", items.size()));
  }
  return ValidateDistinctTexts(
      items, [&] { return absl::StrCat(prefix, name); }, what);
}

// A list field's length: 1 to `limit` entries.
absl::Status ValidateCount(int count, int limit, absl::string_view field) {
  if (count == 0) return InvalidField(field, "must not be empty");
  if (count > limit) {
    return InvalidField(
        field, absl::StrCat("at most ", limit, " per call, got ", count));
  }
  return absl::OkStatus();
}

// One (component type, component, concept) triple of a list entry at
// `field` (built only on failure), normalized.
template <typename FieldName>
absl::StatusOr<ConceptPair> ValidateConceptPair(v1::ComponentType proto_type,
                                                const std::string& component,
                                                const std::string& concept_text,
                                                FieldName field) {
  absl::StatusOr<ComponentType> type = ComponentTypeFromProto(proto_type);
  if (!type.ok()) {
    return InvalidField(
        absl::StrCat(field(), ".component_type"),
        absl::StrCat("unknown value ", static_cast<int>(proto_type)));
  }
  if (const std::string problem = TextProblem(component); !problem.empty()) {
    return InvalidField(absl::StrCat(field(), ".component"), problem);
  }
  if (const std::string problem = TextProblem(concept_text); !problem.empty()) {
    return InvalidField(absl::StrCat(field(), ".concept_text"), problem);
  }
  return ConceptPair{*type, NormalizeText(component),
                     NormalizeText(concept_text)};
}

}  // namespace

absl::Status InvalidField(absl::string_view field, absl::string_view problem) {
  return absl::InvalidArgumentError(absl::StrCat(field, ": ", problem));
}

absl::Status ValidateId(absl::string_view id, absl::string_view field) {
  if (id.empty()) return InvalidField(field, "must not be empty");
  if (id.size() > limits::kIdBytes) {
    return InvalidField(field,
                        absl::StrCat("at most ", limits::kIdBytes, " bytes"));
  }
  for (char c : id) {
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) {
      return InvalidField(field, "must not contain control characters");
    }
  }
  return absl::OkStatus();
}

absl::Status ValidateText(absl::string_view text, absl::string_view field) {
  if (const std::string problem = TextProblem(text); !problem.empty()) {
    return InvalidField(field, problem);
  }
  return absl::OkStatus();
}

absl::Status ValidateTask(const v1::Task& task, absl::string_view field) {
  if (const std::string problem = TextProblem(task.action());
      !problem.empty()) {
    return InvalidField(absl::StrCat(field, ".action"), problem);
  }
  if (const std::string problem = TextProblem(task.activity());
      !problem.empty()) {
    return InvalidField(absl::StrCat(field, ".activity"), problem);
  }
  RETURN_IF_ERROR(ValidateItems(task.objects(), field, ".objects", "object"));
  return ValidateItems(task.locations(), field, ".locations", "location");
}

absl::Status ValidateWorldState(const v1::WorldState& state,
                                absl::string_view prefix) {
  if (state.variables_size() > limits::kStateVariables) {
    return InvalidField(absl::StrCat(prefix, "state.variables"),
                        absl::StrCat("at most ", limits::kStateVariables,
                                     ", got ", state.variables_size()));
  }
  for (int i = 0; i < state.variables_size(); ++i) {
    if (const std::string problem = TextProblem(state.variables(i).name());
        !problem.empty()) {
      return InvalidField(absl::StrCat(prefix, "state.variables[", i, "].name"),
                          problem);
    }
  }
  return absl::OkStatus();
}

absl::Status ValidateVocabulary(const Vocabulary& vocabulary,
                                absl::string_view field) {
  if (vocabulary.TotalConcepts() > limits::kConceptsPerVocabulary) {
    return InvalidField(
        field,
        absl::StrCat("at most ", limits::kConceptsPerVocabulary,
                     " concepts in all, got ", vocabulary.TotalConcepts()));
  }
  if (vocabulary.state_variables.size() > limits::kStateVariables) {
    return InvalidField(field, absl::StrCat("at most ", limits::kStateVariables,
                                            " state variables, got ",
                                            vocabulary.state_variables.size()));
  }
  for (ComponentType type : kAllComponentTypes) {
    if (absl::Status s = ValidateDistinctTexts(
            vocabulary.ConceptsOf(type),
            [&] {
              return absl::StrCat(field, ".", ComponentTypeName(type),
                                  "_concepts");
            },
            "a concept");
        !s.ok()) {
      return s;
    }
  }
  return ValidateDistinctTexts(
      vocabulary.state_variables,
      [&] { return absl::StrCat(field, ".state_variables"); },
      "a state variable");
}

absl::Status ValidateNumExplanations(int num_explanations,
                                     absl::string_view field) {
  if (num_explanations < 0 || num_explanations > limits::kExplanations) {
    return InvalidField(field, absl::StrCat("must be 0-", limits::kExplanations,
                                            ", got ", num_explanations));
  }
  return absl::OkStatus();
}

absl::Status ValidateConfidenceFloor(double floor, absl::string_view field) {
  // Written so that NaN fails too.
  if (!(floor >= 0 && floor <= 1)) {
    return InvalidField(field, absl::StrCat("must be in [0, 1], got ", floor));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<ConceptPair>> ValidateScoreQueries(
    const google::protobuf::RepeatedPtrField<v1::ScoreQuery>& queries) {
  RETURN_IF_ERROR(
      ValidateCount(queries.size(), limits::kScoreQueries, "queries"));
  std::vector<ConceptPair> pairs;
  pairs.reserve(queries.size());
  for (int i = 0; i < queries.size(); ++i) {
    const v1::ScoreQuery& query = queries[i];
    ASSIGN_OR_RETURN(
        ConceptPair pair,
        ValidateConceptPair(query.component_type(), query.component(),
                            query.concept_text(),
                            [i] { return absl::StrCat("queries[", i, "]"); }));
    pairs.push_back(std::move(pair));
  }
  return pairs;
}

absl::Status ValidateEmbedTexts(
    const google::protobuf::RepeatedPtrField<std::string>& texts) {
  RETURN_IF_ERROR(ValidateCount(texts.size(), limits::kScoreQueries, "texts"));
  for (int i = 0; i < texts.size(); ++i) {
    if (const std::string problem = TextProblem(texts[i]); !problem.empty()) {
      return InvalidField(absl::StrCat("texts[", i, "]"), problem);
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<ConceptPair>> ValidateScoreRecords(
    const google::protobuf::RepeatedPtrField<v1::ScoreRecord>& records) {
  RETURN_IF_ERROR(
      ValidateCount(records.size(), limits::kImportScoresRecords, "records"));
  std::vector<ConceptPair> pairs;
  pairs.reserve(records.size());
  for (int i = 0; i < records.size(); ++i) {
    const v1::ScoreRecord& record = records[i];
    auto field = [i] { return absl::StrCat("records[", i, "]"); };
    ASSIGN_OR_RETURN(
        ConceptPair pair,
        ValidateConceptPair(record.component_type(), record.component(),
                            record.concept_text(), field));
    if (record.rating() < 1 || record.rating() > 10) {
      return InvalidField(absl::StrCat(field(), ".rating"),
                          absl::StrCat("must be 1-10, got ", record.rating()));
    }
    pairs.push_back(std::move(pair));
  }
  return pairs;
}

int64_t PredictionTokens(const v1::Task& task, const Vocabulary& vocabulary) {
  auto concepts = [&](ComponentType type) {
    return static_cast<int64_t>(vocabulary.ConceptsOf(type).size());
  };
  return 1 + concepts(ComponentType::kAction) +
         concepts(ComponentType::kActivity) +
         task.objects_size() * concepts(ComponentType::kObject) +
         task.locations_size() * concepts(ComponentType::kLocation) +
         static_cast<int64_t>(vocabulary.state_variables.size());
}

}  // namespace taaco

namespace taaco {

absl::StatusOr<int> ValidatePageSize(int page_size, int default_size,
                                     int max_size, absl::string_view field) {
  if (page_size == 0) return default_size;
  if (page_size < 1 || page_size > max_size) {
    return InvalidField(field, absl::StrCat("must be 0-", max_size));
  }
  return page_size;
}

absl::StatusOr<TimeRangeMillis> ValidateTimeRange(
    const google::protobuf::Timestamp* start,
    const google::protobuf::Timestamp* end) {
  using google::protobuf::util::TimeUtil;
  auto valid = [](const google::protobuf::Timestamp& t) {
    return t.seconds() >= TimeUtil::kTimestampMinSeconds &&
           t.seconds() <= TimeUtil::kTimestampMaxSeconds && t.nanos() >= 0 &&
           t.nanos() <= 999999999;
  };
  TimeRangeMillis range{std::numeric_limits<int64_t>::min(),
                        std::numeric_limits<int64_t>::max()};
  if (start != nullptr) {
    if (!valid(*start)) {
      return InvalidField("start_time", "not a valid timestamp");
    }
    range.start_unix_ms = TimeUtil::TimestampToMilliseconds(*start);
  }
  if (end != nullptr) {
    if (!valid(*end)) {
      return InvalidField("end_time", "not a valid timestamp");
    }
    range.end_unix_ms = TimeUtil::TimestampToMilliseconds(*end);
  }
  if (range.end_unix_ms <= range.start_unix_ms) {
    return InvalidField("end_time", "must be after start_time");
  }
  return range;
}

}  // namespace taaco
