#include "services/personalization/model_registry.h"

#include "absl/strings/str_cat.h"

namespace taaco {

ModelRegistry::ModelRegistry(ModelStore* store, size_t capacity)
    : store_(store), capacity_(std::max<size_t>(1, capacity)) {}

absl::StatusOr<std::shared_ptr<const ServingModel>> ModelRegistry::Get(
    const std::string& user_id) {
  {
    absl::MutexLock lock(&mutex_);
    auto it = entries_.find(user_id);
    if (it != entries_.end()) {
      recency_.splice(recency_.begin(), recency_, it->second.position);
      return it->second.model;
    }
  }
  // Load outside the lock: deserializing takes a while and other users'
  // predictions must not wait for it.
  absl::StatusOr<std::optional<ModelRecord>> record = store_->Latest(user_id);
  if (!record.ok()) return record.status();
  if (!record->has_value()) {
    return absl::NotFoundError(absl::StrCat("user ", user_id, " has no model"));
  }
  absl::StatusOr<std::unique_ptr<TaacoModel>> model = TaacoModel::Deserialize(
      (*record)->blob, nullptr, TaacoModel::ModelUse::kPredictOnly);
  if (!model.ok()) return model.status();
  auto serving =
      std::make_shared<ServingModel>(*std::move(model), (*record)->meta);
  absl::MutexLock lock(&mutex_);
  auto it = entries_.find(user_id);
  // A retrain may have installed a newer version meanwhile.
  if (it != entries_.end() &&
      it->second.model->meta.version >= serving->meta.version) {
    return it->second.model;
  }
  InsertLocked(user_id, serving);
  return serving;
}

void ModelRegistry::InsertLocked(const std::string& user_id,
                                 std::shared_ptr<const ServingModel> model) {
  auto it = entries_.find(user_id);
  if (it != entries_.end()) {
    it->second.model = std::move(model);
    recency_.splice(recency_.begin(), recency_, it->second.position);
    return;
  }
  recency_.push_front(user_id);
  entries_[user_id] = Entry{std::move(model), recency_.begin()};
  while (entries_.size() > capacity_) {
    entries_.erase(recency_.back());
    recency_.pop_back();
  }
}

void ModelRegistry::Install(const std::string& user_id,
                            std::shared_ptr<const ServingModel> model) {
  absl::MutexLock lock(&mutex_);
  InsertLocked(user_id, std::move(model));
}

void ModelRegistry::Remove(const std::string& user_id) {
  absl::MutexLock lock(&mutex_);
  auto it = entries_.find(user_id);
  if (it == entries_.end()) return;
  recency_.erase(it->second.position);
  entries_.erase(it);
}

}  // namespace taaco
