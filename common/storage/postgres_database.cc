#include "common/storage/postgres_database.h"

#include <libpq-fe.h>

#include <cctype>
#include <cstdlib>
#include <optional>
#include <utility>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/storage/sql_placeholders.h"
#include "common/util/structured_log.h"

namespace taaco {
namespace {

// SQLSTATE classes: 08 connection, 53 resources, 57 operator intervention,
// 40 transaction rollback (serialization, deadlock): worth retrying.
absl::Status PostgresError(PGconn* connection, const PGresult* result,
                           absl::string_view sql) {
  const char* state = result != nullptr
                          ? PQresultErrorField(result, PG_DIAG_SQLSTATE)
                          : nullptr;
  const std::string code = state != nullptr ? state : "";
  const std::string detail = result != nullptr ? PQresultErrorMessage(result)
                                               : PQerrorMessage(connection);
  Log(LogLevel::kWarning, "postgres_error",
      {{"sqlstate", code},
       {"error", detail.substr(0, 300)},
       {"sql", std::string(sql.substr(0, 200))}});
  const std::string message = absl::StrCat(
      "storage: PostgreSQL error ", code.empty() ? "(connection)" : code);
  if (code.empty() || PQstatus(connection) == CONNECTION_BAD) {
    return absl::UnavailableError(message);
  }
  const std::string klass = code.substr(0, 2);
  if (klass == "08" || klass == "53" || klass == "57" || klass == "40") {
    return absl::UnavailableError(message);
  }
  if (klass == "XX") return absl::DataLossError(message);
  return absl::InternalError(message);
}

// ?N -> $N; returns the highest N.
std::string TranslatePlaceholders(absl::string_view sql, int& parameters) {
  std::string out;
  out.reserve(sql.size());
  parameters = 0;
  size_t copied = 0;
  for (const SqlPlaceholder& placeholder : FindSqlPlaceholders(sql)) {
    if (placeholder.length == 1) continue;  // a bare '?' stays
    absl::StrAppend(
        &out, sql.substr(copied, placeholder.position - copied), "$",
        sql.substr(placeholder.position + 1, placeholder.length - 1));
    parameters = std::max(parameters, placeholder.number);
    copied = placeholder.position + placeholder.length;
  }
  absl::StrAppend(&out, sql.substr(copied));
  return out;
}

class PostgresStatementImpl final : public SqlStatementImpl {
 public:
  PostgresStatementImpl(PostgresDatabase* database, PGconn* connection,
                        std::string sql, int parameters)
      : database_(database),
        connection_(connection),
        sql_(std::move(sql)),
        values_(parameters),
        binary_(parameters, 0) {}
  ~PostgresStatementImpl() override { Clear(); }

  void Bind(int index, int64_t value) override {
    Set(index, std::to_string(value), false);
  }
  void Bind(int index, double value) override {
    // Every digit: StrCat would keep six.
    Set(index, absl::StrFormat("%.17g", value), false);
  }
  void Bind(int index, absl::string_view text) override {
    Set(index, std::string(text), false);
  }
  void BindBlob(int index, absl::string_view bytes) override {
    Set(index, std::string(bytes), true);
  }

  absl::StatusOr<bool> Step() override {
    if (result_ == nullptr) {
      if (absl::Status s = Execute(); !s.ok()) return s;
      row_ = 0;
    } else {
      ++row_;
    }
    return row_ < PQntuples(result_);
  }
  absl::Status Run() override {
    if (result_ == nullptr) return Execute();
    row_ = PQntuples(result_);
    return absl::OkStatus();
  }
  absl::Status Start() override {
    if (result_ != nullptr) return absl::OkStatus();
    if (absl::Status s = Execute(); !s.ok()) return s;
    row_ = -1;
    return absl::OkStatus();
  }
  void Reset() override { Clear(); }

  // Pipeline mode: queues the statement on the connection, which must have
  // prepared it (Prepare, outside the pipeline) if it has a name.
  bool Send() {
    Clear();
    ParameterPointers parameters = Parameters();
    const int count = static_cast<int>(parameters.values.size());
    if (!name_.empty()) {
      return PQsendQueryPrepared(connection_, name_.c_str(), count,
                                 parameters.values.data(),
                                 parameters.lengths.data(), binary_.data(),
                                 /*resultFormat=*/0) == 1;
    }
    return PQsendQueryParams(connection_, sql_.c_str(), count, nullptr,
                             parameters.values.data(),
                             parameters.lengths.data(), binary_.data(),
                             /*resultFormat=*/0) == 1;
  }
  // The server parses and plans a statement once per connection, not at
  // every execution.
  absl::Status Prepare() {
    absl::StatusOr<std::string> name =
        database_->PreparedName(sql_, static_cast<int>(values_.size()));
    if (!name.ok()) return name.status();
    name_ = *std::move(name);
    return absl::OkStatus();
  }
  // Pipeline mode: takes the statement's result (owned from now on).
  absl::Status Accept(PGresult* result) {
    Clear();
    const ExecStatusType status = PQresultStatus(result);
    if (status == PGRES_TUPLES_OK || status == PGRES_COMMAND_OK) {
      result_ = result;
      return absl::OkStatus();
    }
    absl::Status error = status == PGRES_PIPELINE_ABORTED
                             ? absl::AbortedError(
                                   "storage: not run, an earlier statement of "
                                   "its pipeline failed")
                             : Failure(result);
    PQclear(result);
    return error;
  }

  int64_t ColumnInt(int column) const override {
    int64_t value = 0;
    (void)absl::SimpleAtoi(Cell(column), &value);
    return value;
  }
  double ColumnDouble(int column) const override {
    double value = 0;
    (void)absl::SimpleAtod(Cell(column), &value);
    return value;
  }
  std::string ColumnText(int column) const override {
    return std::string(Cell(column));
  }
  std::string ColumnBlob(int column) const override {
    size_t length = 0;
    unsigned char* bytes = PQunescapeBytea(
        reinterpret_cast<const unsigned char*>(Cell(column).data()), &length);
    if (bytes == nullptr) return "";
    std::string out(reinterpret_cast<char*>(bytes), length);
    PQfreemem(bytes);
    return out;
  }

 private:
  void Set(int index, std::string value, bool binary) {
    if (index < 1 || index > static_cast<int>(values_.size())) return;
    values_[index - 1] = std::move(value);
    binary_[index - 1] = binary ? 1 : 0;
  }
  absl::string_view Cell(int column) const {
    if (result_ == nullptr || row_ < 0 || row_ >= PQntuples(result_) ||
        column >= PQnfields(result_) || PQgetisnull(result_, row_, column)) {
      return "";
    }
    return absl::string_view(PQgetvalue(result_, row_, column),
                             PQgetlength(result_, row_, column));
  }
  struct ParameterPointers {
    std::vector<const char*> values;
    std::vector<int> lengths;
  };
  ParameterPointers Parameters() const {
    ParameterPointers out;
    out.values.resize(values_.size());
    out.lengths.resize(values_.size());
    for (size_t i = 0; i < values_.size(); ++i) {
      out.values[i] = values_[i].has_value() ? values_[i]->data() : nullptr;
      out.lengths[i] =
          values_[i].has_value() ? static_cast<int>(values_[i]->size()) : 0;
    }
    return out;
  }
  absl::Status Execute() {
    if (absl::Status s = Prepare(); !s.ok()) return s;
    ParameterPointers parameters = Parameters();
    const int count = static_cast<int>(parameters.values.size());
    result_ = name_.empty()
                  ? PQexecParams(connection_, sql_.c_str(), count, nullptr,
                                 parameters.values.data(),
                                 parameters.lengths.data(), binary_.data(),
                                 /*resultFormat=*/0)
                  : PQexecPrepared(connection_, name_.c_str(), count,
                                   parameters.values.data(),
                                   parameters.lengths.data(), binary_.data(),
                                   /*resultFormat=*/0);
    const ExecStatusType status = PQresultStatus(result_);
    if (status == PGRES_TUPLES_OK || status == PGRES_COMMAND_OK) {
      return absl::OkStatus();
    }
    absl::Status error = Failure(result_);
    Clear();
    return error;
  }
  absl::Status Failure(const PGresult* result) {
    const char* state = PQresultErrorField(result, PG_DIAG_SQLSTATE);
    // 26000: the server no longer knows the name (a pooler between us that
    // changed the server connection, DISCARD): prepared again next time.
    if (state != nullptr && absl::string_view(state) == "26000") {
      database_->ForgetPrepared();
    }
    return PostgresError(connection_, result, sql_);
  }
  void Clear() {
    if (result_ != nullptr) PQclear(result_);
    result_ = nullptr;
    row_ = -1;
  }

  PostgresDatabase* database_;
  PGconn* connection_;
  std::string sql_;
  std::string name_;  // empty: run unnamed
  std::vector<std::optional<std::string>> values_;
  std::vector<int> binary_;
  PGresult* result_ = nullptr;
  int row_ = -1;
};

}  // namespace

absl::StatusOr<std::unique_ptr<PostgresDatabase>> PostgresDatabase::Open(
    const std::string& url, const std::string& name,
    const std::vector<std::string>& migrations) {
  PGconn* connection = PQconnectdb(url.c_str());
  if (PQstatus(connection) != CONNECTION_OK) {
    // The URL may hold a password: it is not repeated.
    const std::string error = PQerrorMessage(connection);
    PQfinish(connection);
    Log(LogLevel::kError, "postgres_connect_failed", {{"error", error}});
    return absl::UnavailableError(
        "storage: cannot connect to the PostgreSQL server");
  }
  // Notices ("already exists, skipping") are not errors: not printed.
  PQsetNoticeProcessor(
      connection, [](void*, const char*) {}, nullptr);
  std::unique_ptr<PostgresDatabase> database(new PostgresDatabase(connection));
  if (absl::Status s = database->Migrate(name, migrations); !s.ok()) return s;
  return database;
}

PostgresDatabase::~PostgresDatabase() { PQfinish(connection_); }

absl::Status PostgresDatabase::EnsureConnected() {
  if (PQstatus(connection_) == CONNECTION_OK) return absl::OkStatus();
  PQreset(connection_);
  prepared_.clear();  // a new connection knows none
  if (PQstatus(connection_) == CONNECTION_OK) {
    Log(LogLevel::kWarning, "postgres_reconnected", {});
    return absl::OkStatus();
  }
  return absl::UnavailableError(
      "storage: the PostgreSQL server is unreachable");
}

absl::StatusOr<SqlStatement> PostgresDatabase::Prepare(absl::string_view sql) {
  int parameters = 0;
  std::string translated = TranslatePlaceholders(sql, parameters);
  return SqlStatement(std::make_unique<PostgresStatementImpl>(
      this, connection_, std::move(translated), parameters));
}

absl::StatusOr<std::string> PostgresDatabase::PreparedName(
    const std::string& sql, int parameters) {
  if (auto it = prepared_.find(sql); it != prepared_.end()) return it->second;
  // The stores' SQL is a fixed set; past this, statements run unnamed.
  if (prepared_.size() >= kMaxPreparedStatements) return std::string();
  // Never reused: a forgotten name may still exist on the server.
  std::string name = absl::StrCat("taaco_", ++prepared_serial_);
  PGresult* result =
      PQprepare(connection_, name.c_str(), sql.c_str(), parameters, nullptr);
  const bool ok = PQresultStatus(result) == PGRES_COMMAND_OK;
  absl::Status error =
      ok ? absl::OkStatus() : PostgresError(connection_, result, sql);
  PQclear(result);
  if (!error.ok()) return error;
  prepared_.emplace(sql, name);
  return name;
}

void PostgresDatabase::ForgetPrepared() { prepared_.clear(); }

absl::Status PostgresDatabase::Execute(absl::string_view sql) {
  const std::string text(sql);
  PGresult* result = PQexec(connection_, text.c_str());
  const ExecStatusType status = PQresultStatus(result);
  absl::Status out = absl::OkStatus();
  if (status != PGRES_COMMAND_OK && status != PGRES_TUPLES_OK) {
    out = PostgresError(connection_, result, sql);
  }
  PQclear(result);
  return out;
}

absl::Status PostgresDatabase::RunPipelined(
    absl::Span<SqlStatement* const> statements) {
  if (statements.size() < 2) return SqlDatabase::RunPipelined(statements);
  auto lost = [&](absl::string_view what) {
    Log(LogLevel::kWarning, "postgres_pipeline_failed",
        {{"at", std::string(what)},
         {"error", std::string(PQerrorMessage(connection_)).substr(0, 300)}});
    // Whatever the connection was in the middle of is abandoned with it;
    // the transaction it held is rolled back by the server.
    PQreset(connection_);
    prepared_.clear();
    return absl::UnavailableError(
        absl::StrCat("storage: the PostgreSQL connection failed (", what, ")"));
  };
  for (SqlStatement* statement : statements) {
    if (absl::Status s =
            static_cast<PostgresStatementImpl&>(statement->impl()).Prepare();
        !s.ok()) {
      return s;
    }
  }
  if (PQenterPipelineMode(connection_) != 1) return lost("pipeline mode");
  for (SqlStatement* statement : statements) {
    if (!static_cast<PostgresStatementImpl&>(statement->impl()).Send()) {
      return lost("sending");
    }
  }
  // Blocking sends read the server's answers meanwhile, so a long pipeline
  // cannot deadlock on full socket buffers.
  if (PQpipelineSync(connection_) != 1) return lost("sync");
  absl::Status first_failure = absl::OkStatus();
  for (SqlStatement* statement : statements) {
    PGresult* result = PQgetResult(connection_);
    if (result == nullptr) return lost("results");
    // Each statement's results end with a null.
    while (PGresult* extra = PQgetResult(connection_)) PQclear(extra);
    absl::Status status =
        static_cast<PostgresStatementImpl&>(statement->impl()).Accept(result);
    if (first_failure.ok()) first_failure = status;
  }
  PGresult* sync = PQgetResult(connection_);
  const bool synced =
      sync != nullptr && PQresultStatus(sync) == PGRES_PIPELINE_SYNC;
  PQclear(sync);
  if (!synced || PQexitPipelineMode(connection_) != 1) return lost("sync");
  return first_failure;
}

absl::Status PostgresDatabase::Begin() {
  if (absl::Status s = EnsureConnected(); !s.ok()) return s;
  return Execute("BEGIN");
}

void PostgresDatabase::Rollback() {
  // A lost connection's transaction is gone with it.
  if (PQstatus(connection_) == CONNECTION_OK &&
      PQtransactionStatus(connection_) != PQTRANS_IDLE) {
    (void)Execute("ROLLBACK");
  }
}

bool PostgresDatabase::InTransaction() const {
  const PGTransactionStatusType status = PQtransactionStatus(connection_);
  return status == PQTRANS_INTRANS || status == PQTRANS_INERROR ||
         status == PQTRANS_ACTIVE;
}

absl::Status PostgresDatabase::CheckHealth() {
  if (absl::Status s = EnsureConnected(); !s.ok()) return s;
  return Execute("SELECT 1");
}

namespace {

// A lock space's advisory-lock arguments for key ?1. The identities are
// those of earlier releases (one-key locks seeded 0 and 1, two-key classes
// 7305 and 7306), so that replicas of two releases still exclude each other
// during a rolling update.
const char* AdvisoryLockArguments(LockSpace space) {
  switch (space) {
    case LockSpace::kUserFeedback:
      return "hashtextextended(?1, 0)";
    case LockSpace::kModelVersions:
      return "hashtextextended(?1, 1)";
    case LockSpace::kRetrainClaim:
      return "CAST(7305 AS INTEGER), hashtext(?1)";
    case LockSpace::kTrainingLease:
      return "CAST(7306 AS INTEGER), hashtext(?1)";
  }
  return "hashtextextended(?1, 0)";
}

}  // namespace

absl::StatusOr<bool> PostgresDatabase::TryLock(LockSpace space,
                                               absl::string_view key) {
  absl::StatusOr<SqlStatement> take = Prepare(absl::StrCat(
      "SELECT pg_try_advisory_lock(", AdvisoryLockArguments(space), ")"));
  if (!take.ok()) return take.status();
  take->Bind(1, key);
  absl::StatusOr<bool> row = take->Step();
  if (!row.ok()) return row.status();
  return *row && take->ColumnText(0) == "t";
}

absl::Status PostgresDatabase::Unlock(LockSpace space, absl::string_view key) {
  absl::StatusOr<SqlStatement> release = Prepare(absl::StrCat(
      "SELECT pg_advisory_unlock(", AdvisoryLockArguments(space), ")"));
  if (!release.ok()) return release.status();
  return release->Bind(1, key).Run();
}

absl::StatusOr<std::optional<SqlStatement>>
PostgresDatabase::PrepareLockUntilCommit(LockSpace space,
                                         absl::string_view key) {
  absl::StatusOr<SqlStatement> lock = Prepare(absl::StrCat(
      "SELECT pg_advisory_xact_lock(", AdvisoryLockArguments(space), ")"));
  if (!lock.ok()) return lock.status();
  lock->Bind(1, key);
  return std::optional<SqlStatement>(*std::move(lock));
}

absl::Status PostgresDatabase::Migrate(
    const std::string& name, const std::vector<std::string>& migrations) {
  if (absl::Status s = Begin(); !s.ok()) return s;
  auto fail = [&](absl::Status status) {
    Rollback();
    return status;
  };
  // One migrating replica at a time; the others then find nothing to do.
  if (absl::Status s = Execute("SELECT pg_advisory_xact_lock(7305116)");
      !s.ok()) {
    return fail(s);
  }
  if (absl::Status s =
          Execute("CREATE TABLE IF NOT EXISTS taaco_schema_versions ("
                  "  name TEXT PRIMARY KEY, version BIGINT NOT NULL)");
      !s.ok()) {
    return fail(s);
  }
  absl::StatusOr<SqlStatement> select =
      Prepare("SELECT version FROM taaco_schema_versions WHERE name = ?1");
  if (!select.ok()) return fail(select.status());
  select->Bind(1, name);
  absl::StatusOr<bool> row = select->Step();
  if (!row.ok()) return fail(row.status());
  const int64_t version = *row ? select->ColumnInt(0) : 0;
  if (version > static_cast<int64_t>(migrations.size())) {
    return fail(absl::FailedPreconditionError(absl::StrCat(
        "storage: the database's ", name, " schema is version ", version,
        ", newer than this binary knows (", migrations.size(), ")")));
  }
  for (size_t i = version; i < migrations.size(); ++i) {
    if (absl::Status s = Execute(migrations[i]); !s.ok()) return fail(s);
  }
  absl::StatusOr<SqlStatement> record = Prepare(
      "INSERT INTO taaco_schema_versions (name, version) VALUES (?1, ?2)"
      " ON CONFLICT (name) DO UPDATE SET version = excluded.version");
  if (!record.ok()) return fail(record.status());
  record->Bind(1, name).Bind(2, static_cast<int64_t>(migrations.size()));
  if (absl::Status s = record->Run(); !s.ok()) return fail(s);
  return Commit();
}

bool IsPostgresSpec(absl::string_view spec) {
  return spec.substr(0, 13) == "postgresql://" ||
         spec.substr(0, 11) == "postgres://";
}

}  // namespace taaco
