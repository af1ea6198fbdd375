# The TAACo model and dataset code. Must not depend on gRPC: the evaluation
# tool, the benchmarks and the tests link it directly.
add_subdirectory(kernels)

add_library(taaco_core STATIC
  adam_optimizer.cc
  concept_score_table.cc
  datapoint_expansion.cc
  dataset_loader.cc
  embedding_similarity.cc
  encoder_layer.cc
  hashed_ngram_embedder.cc
  inference_network.cc
  layer_norm.cc
  linear.cc
  matrix_product.cc
  model_blob.cc
  model_config.cc
  multi_head_attention.cc
  row_l2_normalize.cc
  state_variable_index.cc
  taaco_model.cc
  taaco_network.cc
  task_types.cc
  token_embedding.cc)
target_include_directories(taaco_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(taaco_core PUBLIC
  taaco_kernels taaco_util Eigen3::Eigen nlohmann_json::nlohmann_json
  absl::status absl::statusor absl::strings absl::flat_hash_map)
