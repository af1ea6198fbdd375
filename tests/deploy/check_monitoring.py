#!/usr/bin/env python3
"""Validates the monitoring files without a Prometheus server: the alerting
rules and the scrape configuration with promtool (Debian's prometheus
package), and that the rules and the Grafana dashboard use only metrics the
services export (the metric table of docs/reference.md), that every alert has a
severity and a summary, and that docs/operations.md explains every alert.
"""
import json
import os
import re
import subprocess
import sys

import yaml

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
PROMETHEUS = os.path.join(ROOT, "deploy", "prometheus")
failures = []


def check(condition, message):
    if not condition:
        failures.append(message)


def metric_names(expression):
    names = set(re.findall(r"\b(taaco_[a-z_]+)", expression))
    # A histogram's series are its name with a suffix.
    return {re.sub(r"_(bucket|sum|count)$", "", name) for name in names}


def exported_metrics():
    with open(os.path.join(ROOT, "docs", "reference.md")) as readme:
        text = readme.read()
    exported = set()
    for line in text.splitlines():
        if line.startswith("| `taaco_"):
            cell = line.split("|")[1]
            exported |= {re.sub(r"\{.*", "", name)
                         for name in re.findall(r"`([^`]+)`", cell)}
    return exported


def main():
    for args in (["check", "rules", "alerts.yml"],
                 ["check", "config", "prometheus.yml"]):
        run = subprocess.run(["promtool", *args], cwd=PROMETHEUS,
                             capture_output=True, text=True)
        check(run.returncode == 0,
              "promtool %s: %s%s" % (" ".join(args), run.stdout, run.stderr))

    exported = exported_metrics()
    check(len(exported) > 10, "metric table of docs/reference.md not found")
    with open(os.path.join(PROMETHEUS, "alerts.yml")) as rules_file:
        rules = yaml.safe_load(rules_file)
    with open(os.path.join(ROOT, "docs", "operations.md")) as operations:
        operations_text = operations.read()
    alerts = [rule for group in rules["groups"] for rule in group["rules"]]
    check(len(alerts) >= 7, "expected at least 7 alerts")
    for rule in alerts:
        name = rule["alert"]
        check(rule.get("labels", {}).get("severity") in ("page", "ticket"),
              "%s: severity page or ticket" % name)
        check(rule.get("annotations", {}).get("summary"),
              "%s: no summary" % name)
        check("`%s`" % name in operations_text,
              "%s: not explained in docs/operations.md" % name)
        for metric in metric_names(rule["expr"]):
            check(metric in exported,
                  "%s uses %s, which no service exports" % (name, metric))

    with open(os.path.join(ROOT, "deploy", "grafana",
                           "taaco-dashboard.json")) as dashboard_file:
        dashboard = json.load(dashboard_file)
    panels = dashboard.get("panels", [])
    check(len(panels) >= 8, "dashboard: expected at least 8 panels")
    used = set()
    for panel in panels:
        targets = panel.get("targets", [])
        check(targets, "panel %r has no queries" % panel.get("title"))
        for target in targets:
            used |= metric_names(target.get("expr", ""))
    for metric in used:
        check(metric in exported,
              "dashboard uses %s, which no service exports" % metric)
    for rule in alerts:
        for metric in metric_names(rule["expr"]):
            check(metric in used,
                  "dashboard has no panel of %s (alert %s)" %
                  (metric, rule["alert"]))

    if failures:
        for failure in failures:
            print("check_monitoring: " + failure)
        return 1
    print("check_monitoring: %d alerts, %d panels, all checked" %
          (len(alerts), len(panels)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
