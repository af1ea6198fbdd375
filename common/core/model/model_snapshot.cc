#include "common/core/model/model_snapshot.h"

#include "absl/strings/str_cat.h"
#include "common/core/model/model_blob.h"
#include "common/util/status_macros.h"

namespace taaco {

nn::NetworkShape ModelNetworkShape(const ModelConfig& config,
                                   const Vocabulary& vocabulary, int text_dim) {
  nn::NetworkShape shape;
  shape.text_dim = text_dim;
  shape.num_states = static_cast<int>(vocabulary.state_variables.size());
  shape.part_width = config.part_width;
  shape.heads = config.heads;
  shape.layers = config.layers;
  shape.ff_width = config.ff_width;
  return shape;
}

absl::Status CheckSameEmbedder(const ModelSnapshot& snapshot,
                               const TextEmbedder* embedder) {
  if (embedder == nullptr || embedder->name() == snapshot.embedder_name) {
    return absl::OkStatus();
  }
  return absl::FailedPreconditionError(
      absl::StrCat("model was trained with embedder ", snapshot.embedder_name,
                   ", not ", embedder->name()));
}

std::string EncodeModelSnapshot(const ModelSnapshot& snapshot) {
  ModelBlobWriter writer;
  writer.PutString(snapshot.config.StoredModelString());
  for (ComponentType type : kAllComponentTypes) {
    writer.PutStringList(snapshot.vocabulary.ConceptsOf(type));
  }
  writer.PutStringList(snapshot.vocabulary.state_variables);
  writer.PutString(snapshot.embedder_name);
  writer.PutMatrix("concept_texts", snapshot.concept_texts);
  const auto params = snapshot.network.Params();
  writer.PutU64(params.size());
  for (const nn::Param<float>* param : params) {
    writer.PutMatrix(param->name, param->value);
  }
  return writer.Finish();
}

absl::StatusOr<ModelSnapshot> DecodeModelSnapshot(const std::string& bytes) {
  ASSIGN_OR_RETURN(ModelBlobReader reader, ModelBlobReader::Open(bytes));
  ModelSnapshot snapshot;
  ASSIGN_OR_RETURN(const std::string config_text, reader.GetString());
  // Blobs written before state_true_only existed were trained on signed
  // state values; the written keys override this. Older blobs also carry
  // the training fields, which are parsed and kept; newer ones leave them
  // at their defaults.
  ASSIGN_OR_RETURN(snapshot.config,
                   ModelConfig::Parse("state_true_only=0 " + config_text));
  for (ComponentType type : kAllComponentTypes) {
    ASSIGN_OR_RETURN(snapshot.vocabulary.concepts[static_cast<int>(type)],
                     reader.GetStringList());
  }
  ASSIGN_OR_RETURN(snapshot.vocabulary.state_variables, reader.GetStringList());
  ASSIGN_OR_RETURN(snapshot.embedder_name, reader.GetString());
  RETURN_IF_ERROR(reader.GetMatrix("concept_texts", snapshot.concept_texts));
  if (snapshot.vocabulary.TotalConcepts() != snapshot.concept_texts.rows()) {
    return absl::DataLossError(
        "model blob: concept table does not match vocabulary");
  }
  nn::Rng rng(0);
  snapshot.network.Init(
      ModelNetworkShape(snapshot.config, snapshot.vocabulary,
                        static_cast<int>(snapshot.concept_texts.cols())),
      rng);
  const auto params = snapshot.network.Params();
  ASSIGN_OR_RETURN(const uint64_t count, reader.GetU64());
  if (count != params.size()) {
    return absl::DataLossError("model blob: wrong number of tensors");
  }
  for (nn::Param<float>* param : params) {
    const Eigen::Index rows = param->value.rows(), cols = param->value.cols();
    RETURN_IF_ERROR(reader.GetMatrix(param->name, param->value));
    if (param->value.rows() != rows || param->value.cols() != cols) {
      return absl::DataLossError(
          absl::StrCat("model blob: tensor ", param->name, " has wrong shape"));
    }
    nn::Matrix<float>().swap(param->grad);
  }
  if (!reader.AtEnd()) {
    return absl::DataLossError("model blob: trailing bytes");
  }
  return snapshot;
}

}  // namespace taaco
