#include "tools/eval/evaluation_report.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/core/model/prediction.h"

namespace taaco::eval {
namespace {

using nlohmann::json;

struct Stats {
  double mean = 0;
  double stddev = 0;
};

Stats MeanStd(const std::vector<double>& values) {
  Stats stats;
  if (values.empty()) return stats;
  for (double v : values) stats.mean += v;
  stats.mean /= values.size();
  for (double v : values) stats.stddev += (v - stats.mean) * (v - stats.mean);
  stats.stddev = std::sqrt(stats.stddev / values.size());
  return stats;
}

constexpr const char* kErrorKeys[] = {"performed_prohibited_task",
                                      "skipped_task", "delay_or_disturbance",
                                      "unnecessary_interaction"};

double ErrorValue(const Metrics& m, int k) {
  switch (k) {
    case 0:
      return m.performed_prohibited_task;
    case 1:
      return m.skipped_task;
    case 2:
      return m.delay_or_disturbance;
    default:
      return m.unnecessary_interaction;
  }
}

// Aggregates runs of one (condition, N, persona): mean/std over folds x seeds.
json AggregateRuns(const std::vector<const RunRecord*>& runs) {
  std::vector<double> accuracy, explanation, explanation_all, f1;
  std::array<std::vector<double>, 4> errors;
  int datapoints = 0;
  double train_seconds = 0;
  for (const RunRecord* run : runs) {
    accuracy.push_back(run->metrics.accuracy);
    if (run->metrics.explanation_accuracy >= 0) {
      explanation.push_back(run->metrics.explanation_accuracy);
    }
    if (run->metrics.explanation_accuracy_all >= 0) {
      explanation_all.push_back(run->metrics.explanation_accuracy_all);
    }
    f1.push_back(run->metrics.macro_f1);
    for (int k = 0; k < 4; ++k)
      errors[k].push_back(ErrorValue(run->metrics, k));
    datapoints += run->metrics.datapoints;
    train_seconds += run->train_seconds;
  }
  json out;
  const Stats acc = MeanStd(accuracy);
  out["accuracy"] = acc.mean;
  out["accuracy_std"] = acc.stddev;
  out["explanation_accuracy"] =
      explanation.empty() ? json(nullptr) : json(MeanStd(explanation).mean);
  out["explanation_accuracy_all"] = explanation_all.empty()
                                        ? json(nullptr)
                                        : json(MeanStd(explanation_all).mean);
  out["macro_f1"] = MeanStd(f1).mean;
  for (int k = 0; k < 4; ++k)
    out["errors"][kErrorKeys[k]] = MeanStd(errors[k]).mean;
  out["datapoints"] = datapoints;
  out["runs"] = runs.size();
  out["mean_train_seconds"] = runs.empty() ? 0.0 : train_seconds / runs.size();
  std::vector<double> estimated_pairs, estimated_share;
  for (const RunRecord* run : runs) {
    if (run->estimated_pairs < 0) continue;
    estimated_pairs.push_back(run->estimated_pairs);
    estimated_share.push_back(run->estimated_share);
  }
  if (!estimated_pairs.empty()) {
    out["estimated_pairs"] = MeanStd(estimated_pairs).mean;
    out["estimated_share"] = MeanStd(estimated_share).mean;
  }
  return out;
}

// Mean over personas (each counted once) of per-persona aggregates.
json AverageOverPersonas(const std::vector<json>& per_persona) {
  json out;
  auto mean_of = [&](auto getter) {
    double sum = 0;
    int count = 0;
    for (const json& p : per_persona) {
      const json value = getter(p);
      if (value.is_number()) {
        sum += value.get<double>();
        ++count;
      }
    }
    return count ? json(sum / count) : json(nullptr);
  };
  out["accuracy"] = mean_of([](const json& p) { return p["accuracy"]; });
  out["accuracy_std"] =
      mean_of([](const json& p) { return p["accuracy_std"]; });
  out["explanation_accuracy"] =
      mean_of([](const json& p) { return p["explanation_accuracy"]; });
  out["explanation_accuracy_all"] =
      mean_of([](const json& p) { return p["explanation_accuracy_all"]; });
  out["macro_f1"] = mean_of([](const json& p) { return p["macro_f1"]; });
  for (const char* key : kErrorKeys) {
    out["errors"][key] =
        mean_of([&](const json& p) { return p["errors"][key]; });
  }
  int datapoints = 0;
  for (const json& p : per_persona) datapoints += p["datapoints"].get<int>();
  out["datapoints"] = datapoints;
  out["mean_train_seconds"] =
      mean_of([](const json& p) { return p["mean_train_seconds"]; });
  if (!per_persona.empty() && per_persona[0].contains("estimated_pairs")) {
    out["estimated_pairs"] =
        mean_of([](const json& p) { return p["estimated_pairs"]; });
    out["estimated_share"] =
        mean_of([](const json& p) { return p["estimated_share"]; });
  }
  return out;
}

// Accuracy and prohibited-task rate when a confident-enough threshold makes
// unsure do_now/do_later predictions fall back to remind.
json ConservativeTradeoff(const std::vector<const RunRecord*>& runs) {
  json curve = json::array();
  for (double threshold : {0.0, 0.5, 0.6, 0.7, 0.8, 0.9}) {
    double correct = 0, prohibited = 0, total = 0;
    for (const RunRecord* run : runs) {
      for (size_t i = 0; i < run->outcomes.size(); ++i) {
        const Adaptation predicted =
            ConservativeAdaptation(run->probabilities[i], threshold);
        const Adaptation truth = run->outcomes[i].truth;
        correct += predicted == truth;
        prohibited += ClassifyError(truth, predicted) ==
                      ErrorKind::kPerformedProhibitedTask;
        ++total;
      }
    }
    if (total == 0) continue;
    curve.push_back({{"threshold", threshold},
                     {"accuracy", correct / total},
                     {"performed_prohibited_task", prohibited / total}});
  }
  return curve;
}

std::string Format(const json& value, int decimals = 3) {
  if (!value.is_number()) return "-";
  return absl::StrFormat("%.*f", decimals, value.get<double>());
}

}  // namespace

json ResultToJson(const EvalResult& result, const EvalOptions& options) {
  json report;
  report["wall_seconds"] = result.wall_seconds;
  report["model_config"] = options.model_config.ToString();
  report["personas"] = options.personas;
  report["train_sizes"] = options.train_sizes;
  report["split"] = options.split;
  report["folds"] = options.folds;
  report["seeds"] = options.seeds;
  if (std::find(options.conditions.begin(), options.conditions.end(),
                "taaco_active") != options.conditions.end()) {
    report["active_strategy"] = options.active_strategy;
    report["active_settle"] = options.active_settle;
    report["active_spaced"] = options.active_spaced;
  }
  for (const auto& [condition, reason] : result.skipped) {
    report["skipped"][condition] = reason;
  }
  // condition -> N -> persona -> runs
  std::map<std::string,
           std::map<int, std::map<std::string, std::vector<const RunRecord*>>>>
      grouped;
  for (const RunRecord& run : result.runs) {
    grouped[run.condition][run.train_size][run.persona].push_back(&run);
    json entry = {
        {"persona", run.persona},
        {"fold", run.fold},
        {"seed", run.seed},
        {"N", run.train_size},
        {"condition", run.condition},
        {"train_tasks", run.train_tasks},
        {"train_datapoints", run.train_datapoints},
        {"train_seconds", run.train_seconds},
        {"train_accuracy", run.train_accuracy},
        {"accuracy", run.metrics.accuracy},
        {"explanation_accuracy", run.metrics.explanation_accuracy >= 0
                                     ? json(run.metrics.explanation_accuracy)
                                     : json(nullptr)},
        {"explanation_accuracy_all",
         run.metrics.explanation_accuracy_all >= 0
             ? json(run.metrics.explanation_accuracy_all)
             : json(nullptr)},
        {"macro_f1", run.metrics.macro_f1},
        {"datapoints", run.metrics.datapoints}};
    for (int k = 0; k < 4; ++k)
      entry["errors"][kErrorKeys[k]] = ErrorValue(run.metrics, k);
    if (run.estimated_pairs >= 0) {
      entry["estimated_pairs"] = run.estimated_pairs;
      entry["estimated_share"] = run.estimated_share;
    }
    report["runs"].push_back(entry);
  }
  for (const auto& [condition, by_n] : grouped) {
    for (const auto& [n, by_persona] : by_n) {
      std::vector<json> per_persona;
      std::vector<const RunRecord*> all;
      for (const auto& [persona, runs] : by_persona) {
        json aggregate = AggregateRuns(runs);
        report["per_persona"][persona][condition][std::to_string(n)] =
            aggregate;
        per_persona.push_back(aggregate);
        all.insert(all.end(), runs.begin(), runs.end());
      }
      report["summary"][condition][std::to_string(n)] =
          AverageOverPersonas(per_persona);
      std::vector<double> retrains;
      for (const RunRecord* run : all) {
        retrains.insert(retrains.end(), run->retrain_seconds.begin(),
                        run->retrain_seconds.end());
      }
      if (!retrains.empty()) {
        std::sort(retrains.begin(), retrains.end());
        double sum = 0;
        for (double seconds : retrains) sum += seconds;
        json& summary = report["summary"][condition][std::to_string(n)];
        summary["retrains"] = retrains.size();
        summary["mean_retrain_seconds"] = sum / retrains.size();
        summary["p90_retrain_seconds"] =
            retrains[static_cast<size_t>(0.9 * (retrains.size() - 1))];
      }
      if (condition == "taaco_incremental" && !all.empty()) {
        int checks = 0, rejected_first = 0, rejected = 0, rejected_better = 0,
            promoted_worse = 0;
        int final_prohibited = 0, gated_prohibited = 0, test_points = 0;
        double final_accuracy = 0, gated_accuracy = 0;
        for (const RunRecord* run : all) {
          const RunRecord::Promotions& p = run->promotions;
          checks += p.checks;
          rejected_first += p.rejected_first;
          rejected += p.rejected;
          rejected_better += p.rejected_better;
          promoted_worse += p.promoted_worse;
          final_accuracy += p.final_accuracy / all.size();
          gated_accuracy += p.gated_accuracy / all.size();
          final_prohibited += p.final_prohibited;
          gated_prohibited += p.gated_prohibited;
          test_points += static_cast<int>(run->outcomes.size());
        }
        json& promotion = report["promotion"][std::to_string(n)];
        promotion["checks"] = checks;
        promotion["rejected_first"] = rejected_first;
        promotion["rejected"] = rejected;
        promotion["rejected_share"] =
            checks > 0 ? static_cast<double>(rejected) / checks : 0.0;
        promotion["rejected_better_on_test"] = rejected_better;
        promotion["promoted_worse_on_test"] = promoted_worse;
        promotion["final_accuracy"] = final_accuracy;
        promotion["gated_accuracy"] = gated_accuracy;
        promotion["final_prohibited_rate"] =
            test_points > 0
                ? static_cast<double>(final_prohibited) / test_points
                : 0.0;
        promotion["gated_prohibited_rate"] =
            test_points > 0
                ? static_cast<double>(gated_prohibited) / test_points
                : 0.0;
      }
      if (!all.empty() && !all[0]->probabilities.empty()) {
        report["conservative_tradeoff"][condition][std::to_string(n)] =
            ConservativeTradeoff(all);
      }
    }
  }
  return report;
}

std::string MarkdownReport(const json& report, const EvalOptions& options) {
  const std::string largest = std::to_string(options.train_sizes.back());
  std::vector<std::string> header = {"condition"};
  for (int n : options.train_sizes) header.push_back(absl::StrCat("acc N=", n));
  // Explanation accuracy over correct predictions (this tool's), and over
  // every explained datapoint (the authors' headline).
  header.insert(header.end(),
                {absl::StrCat("expl acc N=", largest), "expl acc (all)",
                 "macro-F1", "prohibited", "skipped", "delay/disturb",
                 "unnec. interaction", "datapoints"});
  std::string out = absl::StrCat("| ", absl::StrJoin(header, " | "), " |\n|");
  for (size_t i = 0; i < header.size(); ++i) out += "---|";
  out += "\n";
  for (const std::string& condition : options.conditions) {
    if (report.contains("skipped") && report["skipped"].contains(condition)) {
      out +=
          absl::StrCat("| ", condition, " | skipped: ",
                       report["skipped"][condition].get<std::string>(), " |\n");
      continue;
    }
    if (!report.contains("summary") || !report["summary"].contains(condition))
      continue;
    const json& by_n = report["summary"][condition];
    std::vector<std::string> row = {condition};
    for (int n : options.train_sizes) {
      const std::string key = std::to_string(n);
      row.push_back(by_n.contains(key)
                        ? absl::StrCat(Format(by_n[key]["accuracy"]), " ± ",
                                       Format(by_n[key]["accuracy_std"], 2))
                        : "-");
    }
    const json& at = by_n.contains(largest) ? by_n[largest] : json::object();
    row.push_back(at.contains("explanation_accuracy")
                      ? Format(at["explanation_accuracy"])
                      : "-");
    row.push_back(at.contains("explanation_accuracy_all")
                      ? Format(at["explanation_accuracy_all"])
                      : "-");
    row.push_back(at.contains("macro_f1") ? Format(at["macro_f1"]) : "-");
    for (const char* key : kErrorKeys) {
      row.push_back(at.contains("errors") ? Format(at["errors"][key]) : "-");
    }
    row.push_back(at.contains("datapoints")
                      ? std::to_string(at["datapoints"].get<int>())
                      : "-");
    out += absl::StrCat("| ", absl::StrJoin(row, " | "), " |\n");
  }
  if (options.personas.size() > 1 && report.contains("per_persona")) {
    out += absl::StrCat("\nPer persona at N=", largest,
                        ": accuracy / explanation accuracy / prohibited-task "
                        "rate\n\n| persona |");
    std::vector<std::string> shown;
    for (const std::string& condition : options.conditions) {
      if (report.contains("summary") && report["summary"].contains(condition)) {
        shown.push_back(condition);
        out += absl::StrCat(" ", condition, " |");
      }
    }
    out += "\n|---|";
    for (size_t i = 0; i < shown.size(); ++i) out += "---|";
    out += "\n";
    for (const std::string& persona : options.personas) {
      if (!report["per_persona"].contains(persona)) continue;
      out += absl::StrCat("| ", persona, " |");
      for (const std::string& condition : shown) {
        const json& by_n = report["per_persona"][persona][condition];
        if (!by_n.contains(largest)) {
          out += " - |";
          continue;
        }
        const json& at = by_n[largest];
        out += absl::StrCat(" ", Format(at["accuracy"]), " / ",
                            Format(at["explanation_accuracy"]), " / ",
                            Format(at["errors"]["performed_prohibited_task"]),
                            " |");
      }
      out += "\n";
    }
  }
  for (const std::string& condition : options.conditions) {
    if (!report.contains("summary") || !report["summary"].contains(condition))
      continue;
    for (const auto& [n, at] : report["summary"][condition].items()) {
      if (!at.contains("mean_retrain_seconds")) continue;
      out += absl::StrFormat(
          "\n%s, N=%s: %d warm retrains, mean %.3f s, p90 %.3f s", condition, n,
          at["retrains"].get<int>(), at["mean_retrain_seconds"].get<double>(),
          at["p90_retrain_seconds"].get<double>());
    }
  }
  if (report.contains("promotion")) {
    for (const auto& [n, at] : report["promotion"].items()) {
      out += absl::StrFormat(
          "\ntaaco_incremental, N=%s, promotion rule: %d of %d retrains "
          "rejected at first, %d (%.3f) still after a second training; "
          "rejected though better on the test fold %d, "
          "promoted though worse %d; final test accuracy %.3f as trained, "
          "%.3f as gated; prohibited-task rate %.4f as trained, %.4f as gated",
          n, at["rejected_first"].get<int>(), at["checks"].get<int>(),
          at["rejected"].get<int>(), at["rejected_share"].get<double>(),
          at["rejected_better_on_test"].get<int>(),
          at["promoted_worse_on_test"].get<int>(),
          at["final_accuracy"].get<double>(),
          at["gated_accuracy"].get<double>(),
          at["final_prohibited_rate"].get<double>(),
          at["gated_prohibited_rate"].get<double>());
    }
  }
  if (report.contains("conservative_tradeoff")) {
    out += absl::StrCat(
        "\nConservative decision rule at N=", largest,
        " (unsure do_now/do_later -> remind): threshold: accuracy / "
        "prohibited-task rate\n\n");
    for (const auto& [condition, by_n] :
         report["conservative_tradeoff"].items()) {
      if (!by_n.contains(largest)) continue;
      std::vector<std::string> points;
      for (const json& point : by_n[largest]) {
        points.push_back(absl::StrFormat(
            "%.1f: %.3f / %.3f", point["threshold"].get<double>(),
            point["accuracy"].get<double>(),
            point["performed_prohibited_task"].get<double>()));
      }
      out += absl::StrCat("- ", condition, ": ", absl::StrJoin(points, "; "),
                          "\n");
    }
  }
  return out;
}

absl::Status WritePlots(const json& report, const EvalOptions& options,
                        const std::string& dir) {
  std::error_code error;
  std::filesystem::create_directories(dir, error);
  if (error) return absl::InternalError(absl::StrCat("cannot create ", dir));
  if (!report.contains("summary")) return absl::OkStatus();
  const std::string accuracy_data = dir + "/accuracy_vs_n.dat";
  const std::string errors_data = dir + "/errors_at_n.dat";
  std::vector<std::string> plotted;
  {
    std::ofstream out(accuracy_data);
    for (const std::string& condition : options.conditions) {
      if (!report["summary"].contains(condition)) continue;
      plotted.push_back(condition);
      out << "# " << condition << "\n";
      for (int n : options.train_sizes) {
        const std::string key = std::to_string(n);
        if (!report["summary"][condition].contains(key)) continue;
        const json& cell = report["summary"][condition][key];
        out << n << " " << cell["accuracy"].get<double>() << " "
            << cell["accuracy_std"].get<double>() << "\n";
      }
      out << "\n\n";
    }
  }
  const std::string largest = std::to_string(options.train_sizes.back());
  {
    std::ofstream out(errors_data);
    out << "condition prohibited skipped delay interaction\n";
    for (const std::string& condition : plotted) {
      if (!report["summary"][condition].contains(largest)) continue;
      const json& errors = report["summary"][condition][largest]["errors"];
      out << condition;
      for (const char* key : kErrorKeys)
        out << " " << errors[key].get<double>();
      out << "\n";
    }
  }
  std::string script = absl::StrCat(
      "set terminal pngcairo size 900,560 noenhanced\n", "set output '", dir,
      "/accuracy_vs_n.png'\n",
      "set title 'Prediction accuracy vs feedback budget (mean over personas, "
      "error bars: std over folds x seeds)'\n",
      "set xlabel 'training tasks N'\nset ylabel 'accuracy'\n",
      "set yrange [0:1]\nset key bottom right\nset grid\n", "plot ");
  for (size_t i = 0; i < plotted.size(); ++i) {
    absl::StrAppend(&script, i ? ", " : "", "'", accuracy_data, "' index ", i,
                    " using 1:2:3 with yerrorlines title '", plotted[i], "'");
  }
  absl::StrAppend(
      &script, "\nset output '", dir, "/errors_at_n.png'\n",
      "set title 'Error breakdown at N=", largest,
      " (fraction of all test datapoints)'\n",
      "set style data histograms\nset style histogram rowstacked\n",
      "set style fill solid 0.8 border -1\nset boxwidth 0.6\n",
      "set xlabel ''\nset ylabel 'error rate'\nset yrange [0:*]\n",
      "set key top left\nset xtics rotate by -20\n", "plot '", errors_data,
      "' using 2:xtic(1) title columnheader(2), ",
      "'' using 3 title columnheader(3), '' using 4 title columnheader(4), ",
      "'' using 5 title columnheader(5)\n");
  const std::string script_path = dir + "/plots.gnuplot";
  {
    std::ofstream out(script_path);
    out << script;
  }
  const std::string command = absl::StrCat("gnuplot '", script_path, "'");
  if (std::system(command.c_str()) != 0) {
    return absl::InternalError("gnuplot failed (is gnuplot installed?)");
  }
  return absl::OkStatus();
}

}  // namespace taaco::eval
