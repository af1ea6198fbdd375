#include "common/storage/sqlite_sql_database.h"

#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/storage/sql_placeholders.h"
#include "common/storage/sqlite_statement.h"

namespace taaco {
namespace {

class SqliteStatementImpl final : public SqlStatementImpl {
 public:
  explicit SqliteStatementImpl(SqliteStatement statement)
      : statement_(std::move(statement)) {}
  void Bind(int index, int64_t value) override {
    statement_.Bind(index, value);
  }
  void Bind(int index, double value) override { statement_.Bind(index, value); }
  void Bind(int index, absl::string_view text) override {
    statement_.Bind(index, text);
  }
  void BindBlob(int index, absl::string_view bytes) override {
    statement_.BindBlob(index, bytes);
  }
  absl::StatusOr<bool> Step() override {
    if (started_.has_value()) {
      const bool row = *started_;
      started_.reset();
      return row;
    }
    return statement_.Step();
  }
  absl::Status Run() override {
    if (started_.has_value()) {
      const bool row = *started_;
      started_.reset();
      if (!row) return absl::OkStatus();
    }
    return statement_.Run();
  }
  // The first step does every change of the statement (a RETURNING
  // statement's too); a query's later rows are read when stepped.
  absl::Status Start() override {
    absl::StatusOr<bool> row = statement_.Step();
    if (!row.ok()) return row.status();
    started_ = *row;
    return absl::OkStatus();
  }
  void Reset() override {
    started_.reset();
    statement_.Reset();
  }
  int64_t ColumnInt(int column) const override {
    return statement_.ColumnInt(column);
  }
  double ColumnDouble(int column) const override {
    return statement_.ColumnDouble(column);
  }
  std::string ColumnText(int column) const override {
    return statement_.ColumnText(column);
  }
  std::string ColumnBlob(int column) const override {
    return statement_.ColumnBlob(column);
  }

 private:
  SqliteStatement statement_;
  // Set by Start: what its step found, returned by the next Step.
  std::optional<bool> started_;
};

}  // namespace

absl::StatusOr<std::unique_ptr<SqliteSqlDatabase>> SqliteSqlDatabase::Open(
    const std::string& path, const std::vector<std::string>& migrations) {
  absl::StatusOr<std::unique_ptr<SqliteDatabase>> database =
      SqliteDatabase::Open(path, migrations);
  if (!database.ok()) return database.status();
  return std::unique_ptr<SqliteSqlDatabase>(
      new SqliteSqlDatabase(*std::move(database)));
}

namespace {

// "?N" placeholders numbered in order (?1, ?2, ...) as plain "?": SQLite
// looks every "?N" up among the statement's earlier parameters, which for a
// multi-row insert of hundreds of them is most of its parse. Unchanged if
// any number is out of order or repeated. (The stores' SQL has no '?'
// inside literals.)
std::string AnonymousPlaceholders(absl::string_view sql) {
  const std::vector<SqlPlaceholder> placeholders = FindSqlPlaceholders(sql);
  for (size_t i = 0; i < placeholders.size(); ++i) {
    if (placeholders[i].number != static_cast<int>(i) + 1) {
      return std::string(sql);
    }
  }
  std::string out;
  out.reserve(sql.size());
  size_t copied = 0;
  for (const SqlPlaceholder& placeholder : placeholders) {
    absl::StrAppend(&out,
                    sql.substr(copied, placeholder.position + 1 - copied));
    copied = placeholder.position + placeholder.length;
  }
  absl::StrAppend(&out, sql.substr(copied));
  return out;
}

}  // namespace

absl::StatusOr<SqlStatement> SqliteSqlDatabase::Prepare(absl::string_view sql) {
  absl::StatusOr<SqliteStatement> statement =
      database_->Prepare(AnonymousPlaceholders(sql));
  if (!statement.ok()) return statement.status();
  return SqlStatement(
      std::make_unique<SqliteStatementImpl>(*std::move(statement)));
}

}  // namespace taaco
