// The RPC handlers of one service (TAACO_FUZZ_<service>, see
// CMakeLists.txt) in-process: the first byte picks a method, the rest is
// parsed as its request (inputs that are not one are skipped). Whatever the
// request, a handler answers with a status: no crash, leak or undefined
// behaviour.
#include <openssl/crypto.h>

#include <chrono>
#include <cstddef>
#include <cstdint>

#include "tests/stack/in_process_services.h"

namespace {

using namespace taaco;  // NOLINT: a fuzzer's one file

testing::InProcessServices& Services() {
  static testing::InProcessServices* services = [] {
    // Never destroyed: the services' threads run until the process ends,
    // so OpenSSL (HMACs of logged user ids, TLS) must not free its locks at
    // exit under them.
    OPENSSL_init_crypto(OPENSSL_INIT_NO_ATEXIT, nullptr);
    return new testing::InProcessServices();
  }();
  return *services;
}

template <typename Request, typename Response, typename Stub>
void Call(const uint8_t* data, size_t size, Stub& stub,
          grpc::Status (Stub::*method)(grpc::ClientContext*, const Request&,
                                       Response*)) {
  Request request;
  if (!testing::ParseRequest(data, size, request)) return;
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() +
                       std::chrono::seconds(30));
  Response response;
  (void)(stub.*method)(&context, request, &response);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  testing::InProcessServices& services = Services();
#if defined(TAACO_FUZZ_CONCEPT_SCORING)
  using Stub = v1::ConceptScoring::Stub;
  Stub& stub = services.scoring();
  switch (data[0] % 5) {
    case 0:
      return Call(data, size, stub, &Stub::Score), 0;
    case 1:
      return Call(data, size, stub, &Stub::Embed), 0;
    case 2:
      return Call(data, size, stub, &Stub::ImportScores), 0;
    case 3:
      return Call(data, size, stub, &Stub::GetStats), 0;
    default:
      return Call(data, size, stub, &Stub::ListAuditEvents), 0;
  }
#elif defined(TAACO_FUZZ_FEEDBACK_INGEST)
  using Stub = v1::FeedbackIngest::Stub;
  Stub& stub = services.feedback();
  switch (data[0] % 11) {
    case 0:
      return Call(data, size, stub, &Stub::SubmitFeedback), 0;
    case 1:
      return Call(data, size, stub, &Stub::ListFeedback), 0;
    case 2:
      return Call(data, size, stub, &Stub::GetFeedback), 0;
    case 3:
      return Call(data, size, stub, &Stub::DeleteFeedback), 0;
    case 4:
      return Call(data, size, stub, &Stub::DeleteUser), 0;
    case 5:
      return Call(data, size, stub, &Stub::AddConcept), 0;
    case 6:
      return Call(data, size, stub, &Stub::GetVocabulary), 0;
    case 7:
      return Call(data, size, stub, &Stub::ImportPersona), 0;
    case 8:
      return Call(data, size, stub, &Stub::CorrectDecision), 0;
    case 9:
      return Call(data, size, stub, &Stub::ListCorrections), 0;
    default:
      return Call(data, size, stub, &Stub::ListAuditEvents), 0;
  }
#elif defined(TAACO_FUZZ_PERSONALIZATION)
  using Stub = v1::Personalization::Stub;
  Stub& stub = services.personalization();
  switch (data[0] % 12) {
    case 0:
      return Call(data, size, stub, &Stub::Predict), 0;
    case 1:
      return Call(data, size, stub, &Stub::PredictBatch), 0;
    case 2:
      return Call(data, size, stub, &Stub::Train), 0;
    case 3:
      return Call(data, size, stub, &Stub::GetModelInfo), 0;
    case 4:
      return Call(data, size, stub, &Stub::DeleteModel), 0;
    case 5:
      return Call(data, size, stub, &Stub::ListDecisions), 0;
    case 6:
      return Call(data, size, stub, &Stub::GetDecision), 0;
    case 7:
      return Call(data, size, stub, &Stub::DeleteDecisions), 0;
    case 8:
      return Call(data, size, stub, &Stub::RollbackModel), 0;
    case 9:
      return Call(data, size, stub, &Stub::UnpinModel), 0;
    case 10:
      return Call(data, size, stub, &Stub::SuggestQuestions), 0;
    default:
      return Call(data, size, stub, &Stub::ListAuditEvents), 0;
  }
#else
#error "TAACO_FUZZ_<service> must be defined"
#endif
}
