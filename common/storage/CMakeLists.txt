add_library(taaco_storage STATIC
  postgres_database.cc
  sql_database.cc
  sql_placeholders.cc
  sql_transaction.cc
  sqlite_database.cc
  sqlite_error.cc
  sqlite_sql_database.cc
  sqlite_statement.cc
  time_ordered_page.cc)
target_include_directories(taaco_storage PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(taaco_storage PUBLIC
  taaco_util SQLite::SQLite3 PostgreSQL::PostgreSQL
  absl::status absl::statusor absl::strings absl::str_format)
