#ifndef TAACO_TOOLS_EVAL_EVALUATION_REPORT_H_
#define TAACO_TOOLS_EVAL_EVALUATION_REPORT_H_

#include <string>

#include "absl/status/status.h"
#include "nlohmann/json.hpp"
#include "tools/eval/evaluation_runner.h"

namespace taaco::eval {

// summary / per_persona / runs / skipped / wall_seconds, as documented in
// the README.
nlohmann::json ResultToJson(const EvalResult& result,
                            const EvalOptions& options);

// The markdown table: rows = conditions, columns = accuracy per N, then
// explanation accuracy and the error breakdown at the largest N; followed by
// the conservative decision rule's trade-off.
std::string MarkdownReport(const nlohmann::json& report,
                           const EvalOptions& options);

// Accuracy-vs-N and error-breakdown PNGs drawn by gnuplot into `dir`.
absl::Status WritePlots(const nlohmann::json& report,
                        const EvalOptions& options, const std::string& dir);

}  // namespace taaco::eval

#endif  // TAACO_TOOLS_EVAL_EVALUATION_REPORT_H_
