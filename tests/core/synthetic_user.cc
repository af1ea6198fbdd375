#include "tests/core/synthetic_user.h"

namespace taaco::testing {

SyntheticUser MakeSyntheticUser() {
  SyntheticUser user;
  Vocabulary& v = user.vocabulary;
  v.concepts[static_cast<int>(ComponentType::kAction)] = {"requires precision",
                                                          "is fun to do"};
  v.concepts[static_cast<int>(ComponentType::kActivity)] = {
      "is a mundane chore"};
  v.concepts[static_cast<int>(ComponentType::kObject)] = {
      "is a fragile object", "can easily hurt someone without intending to"};
  v.concepts[static_cast<int>(ComponentType::kLocation)] = {
      "is a location outside the house"};
  v.state_variables = {"user is asleep", "guests are present", "weekend"};

  struct ObjectSpec {
    const char* name;
    bool fragile;
  };
  const ObjectSpec objects[] = {{"wine glass", true},     {"towel", false},
                                {"porcelain vase", true}, {"sponge", false},
                                {"glass bowl", true},     {"broom", false},
                                {"china plate", true},    {"pillow", false},
                                {"crystal lamp", true},   {"blanket", false}};
  int index = 0;
  for (const ObjectSpec& object : objects) {
    TaskFeedback task;
    task.task.action = std::string("moving the ") + object.name;
    task.task.activity = "tidying up";
    task.task.objects = {object.name};
    task.task.locations = {"living room"};
    const ConceptPair fragile{ComponentType::kObject, object.name,
                              "is a fragile object"};
    PreferenceLevel asleep{Adaptation::kDoLater, {"user is asleep"}, {}, {}};
    PreferenceLevel otherwise{
        object.fragile ? Adaptation::kRemind : Adaptation::kDoNow, {}, {}, {}};
    if (object.fragile) otherwise.explanations = {fragile};
    task.levels = {asleep, otherwise};
    user.feedback.push_back(task);

    // Scores: fragility decides; the other concepts are noise unrelated to
    // the preference.
    const double noise = 0.1 * (index % 4);
    user.scores.Set(ComponentType::kObject, object.name, "is a fragile object",
                    object.fragile ? 0.95 : 0.05);
    user.scores.Set(ComponentType::kObject, object.name,
                    "can easily hurt someone without intending to",
                    0.2 + noise);
    user.scores.Set(ComponentType::kAction, task.task.action,
                    "requires precision", 0.5 + noise);
    user.scores.Set(ComponentType::kAction, task.task.action, "is fun to do",
                    0.3 - noise / 2);
    ++index;
  }
  user.scores.Set(ComponentType::kActivity, "tidying up", "is a mundane chore",
                  0.8);
  user.scores.Set(ComponentType::kLocation, "living room",
                  "is a location outside the house", 0.0);
  return user;
}

ModelConfig OverfitConfig() {
  ModelConfig config;
  config.ff_width = 64;
  config.dropout = 0.0;
  config.state_augmentation = 0.0;
  config.max_epochs = 150;
  config.learning_rate = 3e-3;
  config.batch_size = 8;
  config.seed = 3;
  return config;
}

}  // namespace taaco::testing
