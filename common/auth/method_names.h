#ifndef TAACO_COMMON_AUTH_METHOD_NAMES_H_
#define TAACO_COMMON_AUTH_METHOD_NAMES_H_

// Full gRPC names of every RPC of the three services, as gRPC's :path
// carries them: what the role matrix is keyed by.
namespace taaco::auth::methods {

inline constexpr char kPredict[] = "/taaco.v1.Personalization/Predict";
inline constexpr char kPredictBatch[] =
    "/taaco.v1.Personalization/PredictBatch";
inline constexpr char kTrain[] = "/taaco.v1.Personalization/Train";
inline constexpr char kGetModelInfo[] =
    "/taaco.v1.Personalization/GetModelInfo";
inline constexpr char kDeleteModel[] = "/taaco.v1.Personalization/DeleteModel";
inline constexpr char kRollbackModel[] =
    "/taaco.v1.Personalization/RollbackModel";
inline constexpr char kUnpinModel[] = "/taaco.v1.Personalization/UnpinModel";
inline constexpr char kTrainPrior[] = "/taaco.v1.Personalization/TrainPrior";
inline constexpr char kListDecisions[] =
    "/taaco.v1.Personalization/ListDecisions";
inline constexpr char kGetDecision[] = "/taaco.v1.Personalization/GetDecision";
inline constexpr char kSuggestQuestions[] =
    "/taaco.v1.Personalization/SuggestQuestions";
inline constexpr char kDeleteDecisions[] =
    "/taaco.v1.Personalization/DeleteDecisions";
inline constexpr char kListPersonalizationAuditEvents[] =
    "/taaco.v1.Personalization/ListAuditEvents";

inline constexpr char kSubmitFeedback[] =
    "/taaco.v1.FeedbackIngest/SubmitFeedback";
inline constexpr char kListFeedback[] = "/taaco.v1.FeedbackIngest/ListFeedback";
inline constexpr char kGetFeedback[] = "/taaco.v1.FeedbackIngest/GetFeedback";
inline constexpr char kDeleteFeedback[] =
    "/taaco.v1.FeedbackIngest/DeleteFeedback";
inline constexpr char kDeleteUser[] = "/taaco.v1.FeedbackIngest/DeleteUser";
inline constexpr char kAddConcept[] = "/taaco.v1.FeedbackIngest/AddConcept";
inline constexpr char kGetVocabulary[] =
    "/taaco.v1.FeedbackIngest/GetVocabulary";
inline constexpr char kImportPersona[] =
    "/taaco.v1.FeedbackIngest/ImportPersona";
inline constexpr char kSetPriorConsent[] =
    "/taaco.v1.FeedbackIngest/SetPriorConsent";
inline constexpr char kGetPriorConsent[] =
    "/taaco.v1.FeedbackIngest/GetPriorConsent";
inline constexpr char kListPriorContributors[] =
    "/taaco.v1.FeedbackIngest/ListPriorContributors";
inline constexpr char kCorrectDecision[] =
    "/taaco.v1.FeedbackIngest/CorrectDecision";
inline constexpr char kListCorrections[] =
    "/taaco.v1.FeedbackIngest/ListCorrections";
inline constexpr char kListFeedbackAuditEvents[] =
    "/taaco.v1.FeedbackIngest/ListAuditEvents";

inline constexpr char kScore[] = "/taaco.v1.ConceptScoring/Score";
inline constexpr char kEmbed[] = "/taaco.v1.ConceptScoring/Embed";
inline constexpr char kImportScores[] = "/taaco.v1.ConceptScoring/ImportScores";
inline constexpr char kGetStats[] = "/taaco.v1.ConceptScoring/GetStats";
inline constexpr char kListScoringAuditEvents[] =
    "/taaco.v1.ConceptScoring/ListAuditEvents";

}  // namespace taaco::auth::methods

#endif  // TAACO_COMMON_AUTH_METHOD_NAMES_H_
