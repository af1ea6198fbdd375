#include "common/core/model/model_config.h"

#include <cstdint>
#include <string>
#include <type_traits>
#include <variant>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"

namespace taaco {

ModelConfig ModelConfig::Default() {
  // The member initializers are the default, chosen with taaco-eval on
  // personas A-D (README): feed-forward 128 and 100 epochs at lr 1e-3 train
  // 40 tasks in a few seconds; state augmentation, true-only state values
  // and a third layer are what make the model robust to the irrelevant
  // facts of a complete world state.
  return ModelConfig{};
}

ModelConfig ModelConfig::Paper() {
  ModelConfig config;
  config.layers = 2;
  config.heads = 2;
  config.ff_width = 2048;
  config.max_epochs = 1700;
  config.learning_rate = 1e-4;
  config.batch_size = 16;
  // The authors' loader completes every unknown fact at random, uniformly
  // among the assignments the conflicts allow, in every batch, and feeds
  // facts as 1 (true) and 0 (false).
  config.state_augmentation = 1.0;
  config.state_true_only = true;
  config.early_stop_patience = 0;
  return config;
}

namespace {

// Every configuration field once, in the order ToString writes them; the
// same table parses them back, so a new field cannot be written but not
// read.
using FieldMember = std::variant<int ModelConfig::*, double ModelConfig::*,
                                 bool ModelConfig::*, uint64_t ModelConfig::*>;
struct ConfigField {
  const char* name;
  FieldMember member;
  // What a reader of a stored model needs to answer with it: the network's
  // shape and what its inputs mean. The other fields only shape training.
  bool shapes_stored_model = false;
};
const ConfigField kConfigFields[] = {
    {"part_width", &ModelConfig::part_width, true},
    {"heads", &ModelConfig::heads, true},
    {"layers", &ModelConfig::layers, true},
    {"ff_width", &ModelConfig::ff_width, true},
    {"dropout", &ModelConfig::dropout},
    {"use_concepts", &ModelConfig::use_concepts, true},
    {"max_epochs", &ModelConfig::max_epochs},
    {"learning_rate", &ModelConfig::learning_rate},
    {"batch_size", &ModelConfig::batch_size},
    {"explanation_weight", &ModelConfig::explanation_weight},
    {"state_augmentation", &ModelConfig::state_augmentation},
    {"state_true_only", &ModelConfig::state_true_only, true},
    {"early_stop_patience", &ModelConfig::early_stop_patience},
    {"cosine_decay", &ModelConfig::cosine_decay},
    {"prior_anchor", &ModelConfig::prior_anchor},
    {"seed", &ModelConfig::seed},
};

// Booleans read and write as 0 / 1.
bool ParseField(absl::string_view value, bool& out) {
  int flag = 0;
  if (!absl::SimpleAtoi(value, &flag)) return false;
  out = flag != 0;
  return true;
}
bool ParseField(absl::string_view value, double& out) {
  return absl::SimpleAtod(value, &out);
}
template <typename Integer>
bool ParseField(absl::string_view value, Integer& out) {
  return absl::SimpleAtoi(value, &out);
}

}  // namespace

std::string ModelConfig::ToString() const { return FieldsToString(false); }

std::string ModelConfig::StoredModelString() const {
  return FieldsToString(true);
}

std::string ModelConfig::FieldsToString(bool stored_model_only) const {
  std::string text;
  for (const ConfigField& field : kConfigFields) {
    if (stored_model_only && !field.shapes_stored_model) continue;
    std::visit(
        [&](auto member) {
          const auto& value = this->*member;
          absl::StrAppend(&text, text.empty() ? "" : " ", field.name, "=");
          if constexpr (std::is_same_v<std::decay_t<decltype(value)>, bool>) {
            absl::StrAppend(&text, value ? 1 : 0);
          } else {
            absl::StrAppend(&text, value);
          }
        },
        field.member);
  }
  return text;
}

absl::StatusOr<ModelConfig> ModelConfig::Parse(const std::string& text) {
  return ModelConfig().WithOverrides(text);
}

absl::StatusOr<ModelConfig> ModelConfig::WithOverrides(
    const std::string& text) const {
  ModelConfig config = *this;
  for (absl::string_view entry : absl::StrSplit(text, ' ', absl::SkipEmpty())) {
    std::vector<absl::string_view> kv =
        absl::StrSplit(entry, absl::MaxSplits('=', 1));
    if (kv.size() != 2) {
      return absl::InvalidArgumentError(
          absl::StrCat("config: bad field ", entry));
    }
    const absl::string_view key = kv[0], value = kv[1];
    const ConfigField* field = nullptr;
    for (const ConfigField& candidate : kConfigFields) {
      if (key == candidate.name) field = &candidate;
    }
    if (field == nullptr) {
      return absl::InvalidArgumentError(
          absl::StrCat("config: unknown key ", key));
    }
    const bool ok = std::visit(
        [&](auto member) { return ParseField(value, config.*member); },
        field->member);
    if (!ok) {
      return absl::InvalidArgumentError(
          absl::StrCat("config: bad value for ", key));
    }
  }
  if (config.part_width <= 0 || config.heads <= 0 || config.layers <= 0 ||
      config.ff_width <= 0 || (3 * config.part_width) % config.heads != 0 ||
      config.batch_size <= 0 || config.max_epochs < 0 || config.dropout < 0 ||
      config.dropout >= 1 || config.prior_anchor < 0) {
    return absl::InvalidArgumentError("config: values out of range");
  }
  return config;
}

}  // namespace taaco
