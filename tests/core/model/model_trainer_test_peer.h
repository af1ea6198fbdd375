#ifndef TAACO_TESTS_CORE_MODEL_MODEL_TRAINER_TEST_PEER_H_
#define TAACO_TESTS_CORE_MODEL_MODEL_TRAINER_TEST_PEER_H_

#include "common/core/model/model_trainer.h"
#include "common/core/nn/taaco_network.h"

namespace taaco {

// What tests reach inside a ModelTrainer for: its float network, to perturb
// weights and to run forward and backward passes on hand-made batches.
class ModelTrainerTestPeer {
 public:
  static nn::TaacoNetwork<float>& Network(ModelTrainer& trainer) {
    return trainer.snapshot_.network;
  }
};

}  // namespace taaco

#endif  // TAACO_TESTS_CORE_MODEL_MODEL_TRAINER_TEST_PEER_H_
