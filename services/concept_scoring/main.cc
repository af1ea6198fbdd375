// taaco-concept-scoring: concept scores and language embeddings over gRPC.
#include <cstdlib>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/str_split.h"
#include "absl/time/time.h"
#include "common/server/audit_log_flags.h"
#include "common/server/service_host.h"
#include "common/server/service_main.h"
#include "common/util/structured_log.h"
#include "services/concept_scoring/concept_scoring_service.h"

ABSL_FLAG(std::string, listen, "127.0.0.1:50051",
          "HOST:PORT to serve on; port 0 picks a free port");
ABSL_FLAG(std::string, db, "var/concept_scoring.db",
          "SQLite file of the score and embedding cache, or a postgresql:// "
          "URL that any number of replicas share (its password from "
          "PGPASSFILE or PGPASSWORD, never in the URL)");
ABSL_FLAG(
    std::string, import_scores, "",
    "Folder of {action,activity,object,location}.jsonl ratings (the "
    "dataset's concept_scores/) imported at start-up as 'gpt-4 (dataset)'");
ABSL_FLAG(std::string, llm_base_url, "",
          "OpenAI-compatible API base, e.g. http://127.0.0.1:8000/v1; empty = "
          "offline (misses are estimated)");
ABSL_FLAG(std::string, llm_model, "gpt-4o-mini", "Chat model asked on a miss");
ABSL_FLAG(std::string, llm_api_key_env, "OPENAI_API_KEY",
          "Environment variable holding the LLM API key (may be unset)");
ABSL_FLAG(int, llm_concurrency, 64, "LLM requests in flight at most");
ABSL_FLAG(int, llm_timeout_ms, 30000, "Timeout of one LLM request");
ABSL_FLAG(int, llm_max_attempts, 4,
          "Attempts per LLM request (429/5xx/timeouts)");
ABSL_FLAG(int, llm_initial_backoff_ms, 250,
          "First retry backoff (doubles, jittered)");
ABSL_FLAG(int, llm_parse_attempts, 2,
          "Times a pair is asked when the answer holds no rating");
ABSL_FLAG(
    std::string, embed_base_url, "",
    "OpenAI-compatible embeddings API base; empty = hashed n-gram embedder");
ABSL_FLAG(std::string, embed_model, "text-embedding-3-small",
          "Embedding model");
ABSL_FLAG(std::string, embed_api_key_env, "OPENAI_API_KEY",
          "Environment variable holding the embeddings API key");
ABSL_FLAG(double, llm_requests_per_second, 50,
          "LLM requests started per second at most, retries included "
          "(0: no limit)");
ABSL_FLAG(double, llm_new_pairs_per_minute, 3000,
          "Pairs not in the cache one caller may have rated per minute; "
          "beyond it Score fails with RESOURCE_EXHAUSTED and a retry delay");
ABSL_FLAG(bool, allow_reserved_score_import, false,
          "Let ImportScores write under the dataset's scorer or the live "
          "LLM's (otherwise only --import_scores and the LLM write them)");
ABSL_FLAG(std::vector<std::string>, trusted_scorers,
          {taaco::ConceptScoringService::kDatasetScorer},
          "Other scorers whose cached ratings are served as hits");

namespace {

std::string EnvOrEmpty(const std::string& name) {
  const char* value = name.empty() ? nullptr : std::getenv(name.c_str());
  return value != nullptr ? value : "";
}

}  // namespace

int main(int argc, char** argv) {
  absl::StatusOr<taaco::ServerSecurityOptions> security =
      taaco::ParseServiceFlags(argc, argv);
  if (!security.ok())
    return taaco::FailedStart("start_failed", security.status());

  taaco::ConceptScoringOptions options;
  options.llm.base_url = absl::GetFlag(FLAGS_llm_base_url);
  options.llm.model = absl::GetFlag(FLAGS_llm_model);
  options.llm.api_key = EnvOrEmpty(absl::GetFlag(FLAGS_llm_api_key_env));
  options.llm.request_timeout =
      absl::Milliseconds(absl::GetFlag(FLAGS_llm_timeout_ms));
  options.llm.max_attempts = absl::GetFlag(FLAGS_llm_max_attempts);
  options.llm.initial_backoff =
      absl::Milliseconds(absl::GetFlag(FLAGS_llm_initial_backoff_ms));
  options.llm.max_requests_per_second =
      absl::GetFlag(FLAGS_llm_requests_per_second);
  options.llm_concurrency = absl::GetFlag(FLAGS_llm_concurrency);
  options.new_pairs_per_minute_per_caller =
      absl::GetFlag(FLAGS_llm_new_pairs_per_minute);
  options.allow_reserved_score_import =
      absl::GetFlag(FLAGS_allow_reserved_score_import);
  options.llm_parse_attempts = absl::GetFlag(FLAGS_llm_parse_attempts);
  options.embed.base_url = absl::GetFlag(FLAGS_embed_base_url);
  options.embed.model = absl::GetFlag(FLAGS_embed_model);
  options.embed.api_key = EnvOrEmpty(absl::GetFlag(FLAGS_embed_api_key_env));
  // 1,024 texts of a few thousand floats each, as JSON.
  options.embed.max_reply_bytes = size_t{64} << 20;
  options.trusted_scorers = absl::GetFlag(FLAGS_trusted_scorers);

  const std::string db = absl::GetFlag(FLAGS_db);
  auto cache_open_failed = [&db](const absl::Status& status) {
    return taaco::FailedStoreOpen("cache_open_failed", db, status);
  };
  absl::StatusOr<std::unique_ptr<taaco::ScoreCache>> cache =
      taaco::ScoreCache::Open(db);
  if (!cache.ok()) return cache_open_failed(cache.status());
  absl::StatusOr<std::unique_ptr<taaco::AuditLog>> audit_log =
      taaco::OpenAuditLogFromFlags(db, taaco::ScoreCache::Schema(),
                                   "concept-scoring");
  if (!audit_log.ok()) return cache_open_failed(audit_log.status());
  taaco::ConceptScoringService service(options, std::move(*cache));
  service.set_audit_log(audit_log->get());
  if (const std::string dir = absl::GetFlag(FLAGS_import_scores);
      !dir.empty()) {
    absl::StatusOr<taaco::ScoreCache::ImportCounts> counts =
        service.ImportDirectory(dir);
    if (!counts.ok()) {
      taaco::Log(
          taaco::LogLevel::kError, "import_failed",
          {{"dir", dir}, {"error", std::string(counts.status().message())}});
      return 1;
    }
    taaco::Log(taaco::LogLevel::kInfo, "scores_imported",
               {{"dir", dir},
                {"written", std::to_string(counts->written)},
                {"unchanged", std::to_string(counts->unchanged)}});
  }
  taaco::Log(
      taaco::LogLevel::kInfo, "concept_scoring_config",
      {{"active_scorer", service.active_scorer()},
       {"cache_entries", std::to_string(service.cache().size())},
       {"llm", options.llm.base_url.empty() ? "none" : options.llm.base_url},
       {"embedder", options.embed.base_url.empty() ? "hashed-char-ngram-256"
                                                   : options.embed.model}});

  taaco::ServiceHost host("concept-scoring");
  service.cache().set_on_writable(
      [&host](bool writable) { host.SetStorageWritable(writable); });
  host.AddService(&service, "taaco.v1.ConceptScoring");
  host.set_audit_log(audit_log->get());
  // Health follows the cache: NOT_SERVING while the SQLite file is unusable.
  host.set_health_check([&service] { return service.cache().CheckHealth(); });
  // Queued LLM work is dropped at once, so that shutdown takes seconds,
  // not the hours a queue of misses could take.
  return taaco::ServeUntilTerminated(host, absl::GetFlag(FLAGS_listen),
                                     *security,
                                     [&service] { service.Shutdown(); });
}
