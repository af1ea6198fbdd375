# The TAACo model and dataset code. Must not depend on gRPC: the evaluation
# tool, the benchmarks and the tests link it directly.
add_subdirectory(kernels)

add_library(taaco_core STATIC
  domain/concept_score_table.cc
  domain/datapoint_expansion.cc
  domain/dataset_loader.cc
  domain/score_estimator.cc
  domain/state_variable_index.cc
  domain/task_types.cc
  domain/vocabulary_union.cc
  model/float_network_prediction.cc
  model/model_blob.cc
  model/model_config.cc
  model/model_featurizer.cc
  model/model_snapshot.cc
  model/model_trainer.cc
  model/prediction.cc
  model/sample_batch.cc
  model/promotion_check.cc
  model/question_ranking.cc
  model/served_model.cc
  nn/adam_optimizer.cc
  nn/encoder_layer.cc
  nn/inference_network.cc
  nn/layer_norm.cc
  nn/linear.cc
  nn/matrix_product.cc
  nn/multi_head_attention.cc
  nn/row_l2_normalize.cc
  nn/taaco_network.cc
  nn/token_embedding.cc
  text/content_words.cc
  text/embedding_similarity.cc
  text/hashed_ngram_embedder.cc
  text/wordnet_senses.cc)
target_include_directories(taaco_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(taaco_core PUBLIC
  taaco_kernels taaco_util Eigen3::Eigen nlohmann_json::nlohmann_json
  absl::status absl::statusor absl::strings absl::flat_hash_map
  absl::synchronization Snowball::stemmer WordNet::wordnet)
