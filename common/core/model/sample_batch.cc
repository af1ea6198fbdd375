#include "common/core/model/sample_batch.h"

#include <algorithm>

namespace taaco {

nn::NetworkBatch<float> MakeSampleBatch(
    const std::vector<const ModelSample*>& samples, int pad_to,
    bool use_concepts, int text_dim, const nn::Matrix<float>& concept_texts,
    nn::Matrix<float>& text_storage) {
  nn::NetworkBatch<float> batch;
  int rows = 0;
  int own_rows = 0;
  for (const ModelSample* sample : samples) {
    rows += std::max(static_cast<int>(sample->tokens.size()), pad_to);
    own_rows += static_cast<int>(sample->own_texts.rows());
  }
  batch.tokens.reserve(rows);
  batch.layout.num_rows = rows;
  const bool own_texts = !use_concepts;
  if (own_texts) text_storage.resize(own_rows, text_dim);
  int own_offset = 0;
  for (const ModelSample* sample : samples) {
    batch.layout.offsets.push_back(static_cast<int>(batch.tokens.size()));
    batch.layout.lengths.push_back(static_cast<int>(sample->tokens.size()));
    for (nn::TokenSpec token : sample->tokens) {
      if (own_texts && token.kind == nn::TokenKind::kConcept) {
        token.text_row += own_offset;
      }
      batch.tokens.push_back(token);
    }
    for (int pad = static_cast<int>(sample->tokens.size()); pad < pad_to;
         ++pad) {
      batch.tokens.push_back({});
    }
    if (own_texts && sample->own_texts.rows() > 0) {
      text_storage.middleRows(own_offset, sample->own_texts.rows()) =
          sample->own_texts;
      own_offset += static_cast<int>(sample->own_texts.rows());
    }
  }
  batch.text_embeddings = own_texts ? &text_storage : &concept_texts;
  batch.labels.assign(samples.size(), -1);
  batch.explanation_positions.resize(samples.size());
  batch.has_explanation.assign(samples.size(), 0);
  return batch;
}

}  // namespace taaco
