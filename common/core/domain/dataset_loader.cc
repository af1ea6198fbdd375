#include "common/core/domain/dataset_loader.h"

#include <fstream>
#include <sstream>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "common/util/file_contents.h"
#include "common/util/text_normalization.h"
#include "nlohmann/json.hpp"

namespace taaco {
namespace {

using nlohmann::json;

// Far deeper than the dataset's files nest (5 levels).
constexpr int kMaxJsonDepth = 32;

absl::StatusOr<json> ParseJson(absl::string_view text, absl::string_view what) {
  // Nothing deeper than the limit is built: a hostile document of a
  // million nested lists costs a pass over its text, not a million values.
  bool too_deep = false;
  json parsed = json::parse(
      text.begin(), text.end(),
      [&too_deep](int depth, json::parse_event_t, json&) {
        if (depth <= kMaxJsonDepth) return true;
        too_deep = true;
        return false;
      },
      /*allow_exceptions=*/false);
  if (too_deep) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": nested deeper than ", kMaxJsonDepth, " levels"));
  }
  if (parsed.is_discarded()) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": invalid JSON"));
  }
  return parsed;
}

absl::StatusOr<std::vector<std::string>> StringList(const json& value,
                                                    absl::string_view what) {
  if (!value.is_array()) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": expected a list"));
  }
  std::vector<std::string> out;
  for (const json& element : value) {
    if (!element.is_string()) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": expected strings"));
    }
    out.push_back(element.get<std::string>());
  }
  return out;
}

absl::StatusOr<std::vector<ConceptPair>> ConceptPairs(const json& value,
                                                      absl::string_view what) {
  std::vector<ConceptPair> out;
  if (value.is_null()) return out;
  if (!value.is_array()) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": expected a list"));
  }
  for (const json& triple : value) {
    if (!triple.is_array() || triple.size() != 3 || !triple[0].is_string() ||
        !triple[1].is_string() || !triple[2].is_string()) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": expected [type, item, concept] triples"));
    }
    absl::StatusOr<ComponentType> type =
        ParseComponentType(triple[0].get<std::string>());
    if (!type.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": ", type.status().message()));
    }
    out.push_back(
        {*type, triple[1].get<std::string>(), triple[2].get<std::string>()});
  }
  return out;
}

// Non-empty lines with their 1-based numbers.
std::vector<std::pair<int, absl::string_view>> Lines(absl::string_view text) {
  std::vector<std::pair<int, absl::string_view>> out;
  int number = 0;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    ++number;
    line = absl::StripAsciiWhitespace(line);
    if (!line.empty()) out.emplace_back(number, line);
  }
  return out;
}

}  // namespace

absl::StatusOr<Vocabulary> ParseVocabularyJson(absl::string_view json_text) {
  absl::StatusOr<json> parsed = ParseJson(json_text, "vocabulary");
  if (!parsed.ok()) return parsed.status();
  if (!parsed->is_object() || !parsed->contains("input") ||
      !(*parsed)["input"].is_object()) {
    return absl::InvalidArgumentError("vocabulary: missing \"input\" object");
  }
  Vocabulary vocabulary;
  const json& input = (*parsed)["input"];
  for (ComponentType type : kAllComponentTypes) {
    const std::string name(ComponentTypeName(type));
    if (!input.contains(name)) continue;
    absl::StatusOr<std::vector<std::string>> list =
        StringList(input[name], absl::StrCat("vocabulary input.", name));
    if (!list.ok()) return list.status();
    vocabulary.concepts[static_cast<int>(type)] = *std::move(list);
  }
  if (parsed->contains("context")) {
    absl::StatusOr<std::vector<std::string>> list =
        StringList((*parsed)["context"], "vocabulary context");
    if (!list.ok()) return list.status();
    vocabulary.state_variables = *std::move(list);
  }
  return vocabulary;
}

absl::StatusOr<std::vector<TaskFeedback>> ParsePreferencesJsonl(
    absl::string_view jsonl_text) {
  std::vector<TaskFeedback> out;
  for (auto [number, line] : Lines(jsonl_text)) {
    const std::string where = absl::StrCat("preferences line ", number);
    absl::StatusOr<json> parsed = ParseJson(line, where);
    if (!parsed.ok()) return parsed.status();
    const json& task_json = *parsed;
    TaskFeedback feedback;
    if (!task_json.is_object() || !task_json.contains("action") ||
        !task_json["action"].is_string() || !task_json.contains("activity") ||
        !task_json["activity"].is_string()) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": needs string \"action\" and \"activity\""));
    }
    feedback.task.action = task_json["action"].get<std::string>();
    feedback.task.activity = task_json["activity"].get<std::string>();
    for (const char* key : {"object", "location"}) {
      if (!task_json.contains(key)) {
        return absl::InvalidArgumentError(
            absl::StrCat(where, ": missing \"", key, "\""));
      }
      absl::StatusOr<std::vector<std::string>> list =
          StringList(task_json[key], absl::StrCat(where, " ", key));
      if (!list.ok()) return list.status();
      (absl::string_view(key) == "object" ? feedback.task.objects
                                          : feedback.task.locations) =
          *std::move(list);
    }
    if (!task_json.contains("preferences") ||
        !task_json["preferences"].is_array()) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": missing \"preferences\" list"));
    }
    for (const json& level_json : task_json["preferences"]) {
      PreferenceLevel level;
      if (!level_json.is_object() || !level_json.contains("action") ||
          !level_json["action"].is_string()) {
        return absl::InvalidArgumentError(
            absl::StrCat(where, ": a preference needs string \"action\""));
      }
      absl::StatusOr<Adaptation> adaptation =
          ParseAdaptation(level_json["action"].get<std::string>());
      if (!adaptation.ok()) {
        return absl::InvalidArgumentError(
            absl::StrCat(where, ": ", adaptation.status().message()));
      }
      level.adaptation = *adaptation;
      if (level_json.contains("conditions")) {
        absl::StatusOr<std::vector<std::string>> conditions =
            StringList(level_json["conditions"], where + " conditions");
        if (!conditions.ok()) return conditions.status();
        level.conditions = *std::move(conditions);
      }
      for (auto [key, target] :
           {std::pair{"explanations", &level.explanations},
            std::pair{"explanations_opposing", &level.opposing_explanations}}) {
        if (!level_json.contains(key)) continue;
        absl::StatusOr<std::vector<ConceptPair>> pairs =
            ConceptPairs(level_json[key], absl::StrCat(where, " ", key));
        if (!pairs.ok()) return pairs.status();
        *target = *std::move(pairs);
      }
      feedback.levels.push_back(std::move(level));
    }
    out.push_back(std::move(feedback));
  }
  return out;
}

absl::StatusOr<std::vector<RatingRecord>> ParseRatingsJsonl(
    ComponentType type, absl::string_view jsonl_text) {
  std::vector<RatingRecord> out;
  for (auto [number, line] : Lines(jsonl_text)) {
    const std::string where =
        absl::StrCat(ComponentTypeName(type), " ratings line ", number);
    absl::StatusOr<json> parsed = ParseJson(line, where);
    if (!parsed.ok()) return parsed.status();
    const json& record = *parsed;
    if (!record.is_object() || !record.contains("item") ||
        !record["item"].is_string() || !record.contains("concept") ||
        !record["concept"].is_string() || !record.contains("match") ||
        !record["match"].is_number_integer()) {
      return absl::InvalidArgumentError(absl::StrCat(
          where, ": needs string item, string concept, integer match"));
    }
    const int rating = record["match"].get<int>();
    if (rating < 1 || rating > 10) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": match ", rating, " outside 1-10"));
    }
    out.push_back({type, record["item"].get<std::string>(),
                   record["concept"].get<std::string>(), rating});
  }
  return out;
}

absl::StatusOr<Vocabulary> TaacoDataset::LoadFactoryVocabulary() const {
  absl::StatusOr<std::string> text =
      ReadFileToString(data_dir_ + "/concepts.json");
  if (!text.ok()) return text.status();
  return ParseVocabularyJson(*text);
}

absl::StatusOr<Vocabulary> TaacoDataset::LoadPersonaVocabulary(
    const std::string& persona) const {
  absl::StatusOr<std::string> text = ReadFileToString(
      absl::StrCat(data_dir_, "/personas/", persona, "/all_concepts.json"));
  if (!text.ok()) return text.status();
  return ParseVocabularyJson(*text);
}

absl::StatusOr<std::vector<TaskFeedback>> TaacoDataset::LoadPersonaFeedback(
    const std::string& persona) const {
  absl::StatusOr<std::string> text = ReadFileToString(
      absl::StrCat(data_dir_, "/personas/", persona, "/preferences.jsonl"));
  if (!text.ok()) return text.status();
  return ParsePreferencesJsonl(*text);
}

absl::StatusOr<std::vector<RatingRecord>> TaacoDataset::LoadRatings() const {
  std::vector<RatingRecord> out;
  for (ComponentType type : kAllComponentTypes) {
    absl::StatusOr<std::string> text = ReadFileToString(absl::StrCat(
        data_dir_, "/concept_scores/", ComponentTypeName(type), ".jsonl"));
    if (!text.ok()) return text.status();
    absl::StatusOr<std::vector<RatingRecord>> records =
        ParseRatingsJsonl(type, *text);
    if (!records.ok()) return records.status();
    out.insert(out.end(), records->begin(), records->end());
  }
  return out;
}

absl::StatusOr<ConceptScoreTable> TaacoDataset::LoadScoreTable() const {
  absl::StatusOr<std::vector<RatingRecord>> records = LoadRatings();
  if (!records.ok()) return records.status();
  ConceptScoreTable table;
  for (const RatingRecord& record : *records) {
    table.Set(record.type, record.item, record.concept_text,
              ConceptScoreTable::RatingToScore(record.rating));
  }
  return table;
}

absl::StatusOr<std::vector<RatedComponentScore>> TaacoDataset::LoadRatedScores()
    const {
  absl::StatusOr<std::vector<RatingRecord>> records = LoadRatings();
  if (!records.ok()) return records.status();
  std::vector<RatedComponentScore> scores;
  absl::flat_hash_map<std::string, size_t> index;
  for (const RatingRecord& record : *records) {
    const auto [it, inserted] = index.try_emplace(
        ConceptScoreTable::Key(record.type, record.item, record.concept_text),
        scores.size());
    if (inserted) {
      scores.push_back({record.type, NormalizeText(record.item),
                        NormalizeText(record.concept_text), 0});
    }
    scores[it->second].score = ConceptScoreTable::RatingToScore(record.rating);
  }
  return scores;
}

}  // namespace taaco
