// The per-method request limits (limits.h) hold every legal request: each
// method's largest legal request, built field by field at the validators'
// limits, fits its method's limit with room to spare.
#include <memory>
#include <string>

#include "common/api/limits.h"
#include "google/protobuf/descriptor.h"
#include "google/protobuf/message.h"
#include "gtest/gtest.h"
#include "taaco/v1/concept_scoring.pb.h"
#include "taaco/v1/feedback_ingest.pb.h"
#include "taaco/v1/personalization.pb.h"

namespace taaco {
namespace {

using google::protobuf::Descriptor;
using google::protobuf::FieldDescriptor;
using google::protobuf::Message;

bool HasRepeatedField(const Descriptor& type) {
  for (int i = 0; i < type.field_count(); ++i) {
    const FieldDescriptor* field = type.field(i);
    if (field->is_repeated()) return true;
    if (field->type() == FieldDescriptor::TYPE_MESSAGE &&
        HasRepeatedField(*field->message_type())) {
      return true;
    }
  }
  return false;
}

// Every field set to its longest encoding: strings at limits::kTextBytes
// (no id or text of any request may be longer), numbers at their widest.
void FillToTheLimits(Message* message) {
  const Descriptor& type = *message->GetDescriptor();
  const google::protobuf::Reflection& reflection = *message->GetReflection();
  for (int i = 0; i < type.field_count(); ++i) {
    const FieldDescriptor* field = type.field(i);
    switch (field->cpp_type()) {
      case FieldDescriptor::CPPTYPE_STRING:
        reflection.SetString(message, field,
                             std::string(limits::kTextBytes, 'x'));
        break;
      case FieldDescriptor::CPPTYPE_MESSAGE:
        FillToTheLimits(reflection.MutableMessage(message, field));
        break;
      case FieldDescriptor::CPPTYPE_INT32:
        reflection.SetInt32(message, field, -1);  // ten bytes as a varint
        break;
      case FieldDescriptor::CPPTYPE_INT64:
        reflection.SetInt64(message, field, -1);
        break;
      case FieldDescriptor::CPPTYPE_BOOL:
        reflection.SetBool(message, field, true);
        break;
      case FieldDescriptor::CPPTYPE_ENUM:
        reflection.SetEnumValue(message, field, -1);
        break;
      case FieldDescriptor::CPPTYPE_DOUBLE:
        reflection.SetDouble(message, field, 1.0);
        break;
      default:
        ADD_FAILURE() << "a field of a type this test does not fill: "
                      << field->full_name();
    }
  }
}

TEST(RequestLimitsTest, EveryRequestWithoutListsIsFarBelowTheSmallLimit) {
  int checked = 0;
  for (const google::protobuf::FileDescriptor* file :
       {v1::ScoreRequest::descriptor()->file(),
        v1::SubmitFeedbackRequest::descriptor()->file(),
        v1::PredictRequest::descriptor()->file()}) {
    ASSERT_EQ(file->service_count(), 1) << file->name();
    const google::protobuf::ServiceDescriptor* service = file->service(0);
    for (int m = 0; m < service->method_count(); ++m) {
      const Descriptor& input = *service->method(m)->input_type();
      if (HasRepeatedField(input)) continue;
      std::unique_ptr<Message> request(
          google::protobuf::MessageFactory::generated_factory()
              ->GetPrototype(&input)
              ->New());
      FillToTheLimits(request.get());
      EXPECT_LT(request->ByteSizeLong(), 4096)
          << service->method(m)->full_name();
      ++checked;
    }
  }
  // Every method limited to kSmallRequestBytes is among them (the model,
  // decision, consent, vocabulary and audit methods, GetStats, the
  // single-feedback reads and deletions, DeleteUser, AddConcept).
  EXPECT_GE(checked, 22);
  static_assert(limits::kSmallRequestBytes >= 4 * 4096);
}

TEST(RequestLimitsTest, TheLargestLegalCorrectionListFitsItsLimit) {
  v1::ListCorrectionsRequest request;
  request.set_user_id(std::string(limits::kIdBytes, 'u'));
  for (int i = 0; i < limits::kCorrectionQueries; ++i) {
    request.add_decision_ids(std::string(limits::kIdBytes, 'd'));
  }
  EXPECT_LT(request.ByteSizeLong(),
            limits::kListCorrectionsRequestBytes * 2 / 3);
}

TEST(RequestLimitsTest, TheLargestLegalCorrectionFitsTheFeedbackLimit) {
  v1::CorrectDecisionRequest request;
  request.set_user_id(std::string(limits::kIdBytes, 'u'));
  request.set_decision_id(std::string(limits::kIdBytes, 'd'));
  request.set_client_request_id(std::string(limits::kIdBytes, 'c'));
  request.set_adaptation(v1::ADAPTATION_REMIND);
  for (int i = 0; i < limits::kConditionsPerLevel; ++i) {
    request.add_conditions(std::string(limits::kTextBytes, 'c'));
  }
  for (int i = 0; i < limits::kExplanationsPerLevel; ++i) {
    v1::ConceptRef* explanation = request.add_explanations();
    explanation->set_component_type(v1::COMPONENT_TYPE_OBJECT);
    explanation->set_component(std::string(limits::kTextBytes, 'o'));
    explanation->set_concept_text(std::string(limits::kTextBytes, 'k'));
  }
  for (int i = 0; i < limits::kNewConceptsPerRequest; ++i) {
    v1::ConceptDefinition* definition = request.add_new_concepts();
    definition->set_component_type(v1::COMPONENT_TYPE_OBJECT);
    definition->set_concept_text(std::string(limits::kTextBytes, 'n'));
  }
  EXPECT_LT(request.ByteSizeLong(), limits::kFeedbackRequestBytes / 4);
}

}  // namespace
}  // namespace taaco
