#!/usr/bin/env python3
"""Validates deploy/k8s without a cluster: each overlay renders with
`kubectl kustomize` (from a copy given the credential files scripts/dev-certs
makes), and in what it renders every container argument is a flag its binary
defines, every file an argument names is mounted from a Secret or ConfigMap
key that exists, every referenced Secret, ConfigMap and key exists, ports
agree between binaries, probes, Services, metrics annotations and
cross-service addresses, and every workload runs non-root with a read-only
root filesystem, resource requests and limits, and gRPC health probes. The
caregiver web app holds no identity (no client certificate, no token, only
the TLS Secret mounted), probes its /healthz over HTTPS, and may reach only
personalization and feedback-ingest."""
import os
import re
import shutil
import subprocess
import sys
import tempfile

import yaml

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
BIN = os.environ.get("TAACO_BIN_DIR", os.path.join(ROOT, "build", "bin"))
BINARIES = {"concept-scoring": "taaco-concept-scoring",
            "personalization": "taaco-personalization",
            "feedback-ingest": "taaco-feedback-ingest"}
APP = "caregiver-web"
APP_BINARY = "taaco-caregiver-web"
failures = []


def check(condition, message):
    if not condition:
        failures.append(message)


_help = {}


def defines(binary, flag):
    if binary not in _help:
        _help[binary] = subprocess.run([os.path.join(BIN, binary), "--helpfull"],
                                       capture_output=True, text=True).stdout
    text = _help[binary]
    return ("--%s " % flag) in text or ("--%s (" % flag) in text


def entrypoint_ports():
    """The gRPC port each image's ENTRYPOINT listens on."""
    dockerfile = open(os.path.join(ROOT, "docker", "Dockerfile")).read()
    ports = {}
    for binary, port in re.findall(r'ENTRYPOINT \["(\S+)", "--listen=0.0.0.0:(\d+)"', dockerfile):
        ports[binary] = int(port)
    return ports


def make_credentials(overlay_dir):
    secrets = os.path.join(overlay_dir, "secrets")
    run = subprocess.run(["bash", os.path.join(ROOT, "scripts", "dev-certs"), secrets],
                         capture_output=True, text=True)
    check(run.returncode == 0, "scripts/dev-certs failed: " + run.stderr)
    for name in ["personalization.token", "feedback-ingest.token"]:
        open(os.path.join(secrets, name), "w").write("token\n")
    for db in ["feedback", "personalization", "scoring"]:
        open(os.path.join(secrets, db + "-db-url"), "w").write(
            "postgresql://taaco_%s@postgres:5432/taaco_%s" % (db, db))
        open(os.path.join(secrets, db + "-db-password"), "w").write("secret")
    open(os.path.join(secrets, "concepts.json"), "w").write("{}")


def check_overlay(name, documents, ports):
    kinds = {}
    for doc in documents:
        kinds.setdefault(doc["kind"], {})[doc["metadata"]["name"]] = doc
    secrets = {n: set(d.get("data", {})) | set(d.get("stringData", {}))
               for n, d in kinds.get("Secret", {}).items()}
    configmaps = {n: set(d.get("data", {})) for n, d in kinds.get("ConfigMap", {}).items()}
    # A CloudNativePG Cluster X makes, when it runs, the Secrets X-app (its
    # owner's credentials) and X-ca, and the Service X-rw (the primary).
    database_hosts = set()
    for cname, cluster in kinds.get("Cluster", {}).items():
        if cluster.get("apiVersion", "").startswith("postgresql.cnpg.io/"):
            secrets[cname + "-app"] = {"username", "password", "host", "port", "dbname",
                                       "uri", "jdbc-uri", "pgpass"}
            secrets[cname + "-ca"] = {"ca.crt", "ca.key"}
            database_hosts.add(cname + "-rw")
    services = kinds.get("Service", {})
    # Generated names carry a hash suffix; references are rewritten to it.
    workloads = dict(kinds.get("Deployment", {}))
    workloads.update(kinds.get("StatefulSet", {}))
    check(set(workloads) == set(BINARIES) | {APP}, "%s: workloads are %s" % (name, sorted(workloads)))
    check_app(name, workloads.get(APP), kinds.get("NetworkPolicy", {}), ports)
    # Every service scales out: a Deployment on PostgreSQL, no local state.
    for wname in BINARIES:
        if wname not in workloads:
            continue
        check(wname in kinds.get("Deployment", {}), "%s/%s: not a Deployment" % (name, wname))
        args = workloads[wname]["spec"]["template"]["spec"]["containers"][0].get("args", [])
        check("--db=$(TAACO_DB_URL)" in args, "%s/%s: --db is not the database URL" % (name, wname))
        check(any(p["spec"]["selector"]["matchLabels"].get("app") == wname
                  for p in kinds.get("PodDisruptionBudget", {}).values()),
              "%s/%s: no PodDisruptionBudget" % (name, wname))
    check(any(h["spec"]["scaleTargetRef"]["name"] == "personalization"
              for h in kinds.get("HorizontalPodAutoscaler", {}).values()),
          name + ": personalization has no HorizontalPodAutoscaler")
    for wname, workload in workloads.items():
        if wname == APP:
            continue
        where = "%s/%s" % (name, wname)
        pod = workload["spec"]["template"]
        spec = pod["spec"]
        labels = pod["metadata"].get("labels", {})
        check(workload["spec"]["selector"]["matchLabels"].items() <= labels.items(),
              where + ": selector does not match the pod labels")
        security = spec.get("securityContext", {})
        check(security.get("runAsNonRoot") is True, where + ": not runAsNonRoot")
        volumes = {v["name"]: v for v in spec.get("volumes", [])}
        for template in workload["spec"].get("volumeClaimTemplates", []):
            volumes[template["metadata"]["name"]] = {"pvc": True}
        for volume in volumes.values():
            if "secret" in volume:
                secret = volume["secret"]["secretName"]
                check(secret in secrets, "%s: Secret %s does not exist" % (where, secret))
                for item in volume["secret"].get("items", []):
                    check(item["key"] in secrets.get(secret, ()),
                          "%s: Secret %s has no key %s" % (where, secret, item["key"]))
            if "configMap" in volume:
                cm = volume["configMap"]["name"]
                check(cm in configmaps, "%s: ConfigMap %s does not exist" % (where, cm))
        check(len(spec["containers"]) == 1, where + ": one container expected")
        container = spec["containers"][0]
        binary = BINARIES.get(wname)
        check(binary and ("taaco/" + wname) in container["image"],
              "%s: image %s is not the service's" % (where, container["image"]))
        csec = container.get("securityContext", {})
        check(csec.get("readOnlyRootFilesystem") is True, where + ": root filesystem writable")
        check(csec.get("allowPrivilegeEscalation") is False, where + ": privilege escalation allowed")
        check("ALL" in csec.get("capabilities", {}).get("drop", []), where + ": capabilities kept")
        resources = container.get("resources", {})
        check({"cpu", "memory"} <= set(resources.get("requests", {})) and
              {"cpu", "memory"} <= set(resources.get("limits", {})),
              where + ": requests and limits for cpu and memory")
        container_ports = {p["name"]: p["containerPort"] for p in container.get("ports", [])}
        check(container_ports.get("grpc") == ports.get(binary),
              "%s: grpc port %s, the image listens on %s" % (where, container_ports.get("grpc"), ports.get(binary)))
        # Where each mount's files come from.
        mounts = {}
        for mount in container.get("volumeMounts", []):
            check(mount["name"] in volumes, "%s: mount of unknown volume %s" % (where, mount["name"]))
            mounts[mount["mountPath"]] = volumes.get(mount["name"], {})
        writable = [p for p, v in mounts.items() if "emptyDir" in v or "pvc" in v]
        check("/tmp" in writable, where + ": no writable /tmp")

        def provided(path):
            directory, base = os.path.split(path)
            volume = mounts.get(directory)
            if volume is None:
                return False
            if "secret" in volume:
                items = volume["secret"].get("items")
                keys = [i["path"] for i in items] if items else secrets.get(volume["secret"]["secretName"], ())
                return base in keys
            if "configMap" in volume:
                return base in configmaps.get(volume["configMap"]["name"], ())
            return "pvc" in volume or "emptyDir" in volume

        env = {e["name"]: e for e in container.get("env", [])}
        for e in env.values():
            ref = e.get("valueFrom", {}).get("secretKeyRef")
            if ref and not ref.get("optional"):
                check(ref["key"] in secrets.get(ref["name"], ()),
                      "%s: env %s names %s/%s, which does not exist" % (where, e["name"], ref["name"], ref["key"]))
        url = env.get("TAACO_DB_URL", {}).get("value")
        if url is not None:
            # A literal URL: the database a Cluster of this overlay serves,
            # its server certificate checked against a mounted CA.
            host = re.match(r"postgresql://[^@/]+@([\w-]+)[:/]", url)
            check(host is not None and host.group(1) in database_hosts,
                  "%s: TAACO_DB_URL names no database of this overlay" % where)
            check(":" not in url.split("//", 1)[1].split("@", 1)[0],
                  where + ": a password in TAACO_DB_URL")
            root = re.search(r"sslrootcert=([^&]+)", url)
            check(root is not None and provided(root.group(1)) and "sslmode=verify-full" in url,
                  where + ": the database's certificate is not verified")
        for argument in container.get("args", []):
            flag, _, value = argument.lstrip("-").partition("=")
            check(defines(binary, flag), "%s: %s does not define --%s" % (where, binary, flag))
            for variable in re.findall(r"\$\((\w+)\)", value):
                check(variable in env, "%s: %s uses $(%s), which is not set" % (where, flag, variable))
            if value.startswith("/etc/taaco/") and flag != "data_dir":
                check(provided(value), "%s: --%s=%s is not a mounted key" % (where, flag, value))
            if flag == "data_dir":
                check(provided(os.path.join(value, "concepts.json")),
                      where + ": --data_dir has no concepts.json")
            match = re.match(r"(?:dns:///)?([\w-]+):(\d+)$", value) if flag.endswith("_addr") else None
            if flag.endswith("_addr"):
                check(match is not None, "%s: --%s=%s is not NAME:PORT" % (where, flag, value))
            if match:
                target = services.get(match.group(1))
                check(target is not None, "%s: --%s names no Service" % (where, flag))
                if target:
                    check(int(match.group(2)) in [p["port"] for p in target["spec"]["ports"]],
                          "%s: --%s port is not Service %s's" % (where, flag, match.group(1)))
            if flag == "metrics_listen":
                port = int(value.rsplit(":", 1)[1])
                check(container_ports.get("metrics") == port, where + ": metrics port not declared")
                annotations = pod["metadata"].get("annotations", {})
                check(annotations.get("prometheus.io/port") == str(port) and
                      annotations.get("prometheus.io/scrape") == "true",
                      where + ": scrape annotations do not point at the metrics port")
        for probe_name in ["readinessProbe", "livenessProbe"]:
            probe = container.get(probe_name, {})
            command = probe.get("exec", {}).get("command", [])
            check(command[:1] == ["taaco-health-probe"], "%s: %s is not the gRPC health probe" % (where, probe_name))
            check("127.0.0.1:%s" % container_ports.get("grpc") in command,
                  "%s: %s does not probe the grpc port" % (where, probe_name))
            for argument in command[1:]:
                if argument.startswith("--"):
                    flag, _, value = argument.lstrip("-").partition("=")
                    check(defines("taaco-health-probe", flag), "%s: taaco-health-probe has no --%s" % (where, flag))
                    check(provided(value), "%s: probe file %s is not mounted" % (where, value))
    for sname, service in services.items():
        selector = service["spec"].get("selector", {})
        matching = [w for w in workloads.values()
                    if selector.items() <= w["spec"]["template"]["metadata"].get("labels", {}).items()]
        check(len(matching) == 1, "%s: Service %s selects %d workloads" % (name, sname, len(matching)))
        for port in service["spec"]["ports"]:
            for w in matching:
                names = [p["name"] for p in w["spec"]["template"]["spec"]["containers"][0].get("ports", [])]
                check(port.get("targetPort") in names, "%s: Service %s targets unknown port %s" % (name, sname, port.get("targetPort")))
    for kind in ["HorizontalPodAutoscaler"]:
        for hname, hpa in kinds.get(kind, {}).items():
            ref = hpa["spec"]["scaleTargetRef"]
            check(ref["name"] in kinds.get(ref["kind"], {}), "%s: %s %s scales nothing" % (name, kind, hname))
    for pname, pdb in kinds.get("PodDisruptionBudget", {}).items():
        selector = pdb["spec"]["selector"]["matchLabels"]
        check(any(selector.items() <= w["spec"]["template"]["metadata"]["labels"].items() for w in workloads.values()),
              "%s: PodDisruptionBudget %s selects nothing" % (name, pname))
    policies = kinds.get("NetworkPolicy", {})
    check(any(p["spec"]["podSelector"] == {} and "Ingress" in p["spec"].get("policyTypes", []) and
              not p["spec"].get("ingress") for p in policies.values()), name + ": no default-deny NetworkPolicy")
    for w in workloads:
        check(any(p["spec"]["podSelector"].get("matchLabels", {}).get("app") == w for p in policies.values()),
              "%s: no NetworkPolicy lets anything reach %s" % (name, w))


def check_app(name, workload, policies, ports):
    where = "%s/%s" % (name, APP)
    check(workload is not None, where + ": missing")
    if workload is None:
        return
    spec = workload["spec"]["template"]["spec"]
    check(spec.get("securityContext", {}).get("runAsNonRoot") is True, where + ": not runAsNonRoot")
    container = spec["containers"][0]
    check(("taaco/" + APP) in container["image"], where + ": image is not the app's")
    csec = container.get("securityContext", {})
    check(csec.get("readOnlyRootFilesystem") is True and csec.get("allowPrivilegeEscalation") is False,
          where + ": root filesystem writable or privilege escalation allowed")
    resources = container.get("resources", {})
    check({"cpu", "memory"} <= set(resources.get("requests", {})) and
          {"cpu", "memory"} <= set(resources.get("limits", {})), where + ": requests and limits")
    port = {p["name"]: p["containerPort"] for p in container.get("ports", [])}.get("https")
    check(port == ports.get(APP_BINARY), "%s: https port %s, the image listens on %s"
          % (where, port, ports.get(APP_BINARY)))
    args = container.get("args", [])
    for argument in args:
        flag = argument.lstrip("-").partition("=")[0]
        check(defines(APP_BINARY, flag), "%s: %s does not define --%s" % (where, APP_BINARY, flag))
        check(flag not in ("tls_client_cert", "tls_client_key", "auth_token_file"),
              "%s holds an identity of its own (--%s)" % (where, flag))
    volumes = {v["name"]: v for v in spec.get("volumes", [])}
    # Without the hash suffix kustomize's generators add.
    mounted_secrets = {re.sub(r"-[a-z0-9]{10}$", "", v["secret"]["secretName"])
                       for v in volumes.values() if "secret" in v}
    check(mounted_secrets == {"taaco-tls"}, "%s mounts Secrets %s; only taaco-tls" % (where, sorted(mounted_secrets)))
    for probe_name in ["readinessProbe", "livenessProbe"]:
        command = container.get(probe_name, {}).get("exec", {}).get("command", [])
        check(command[:1] == ["taaco-health-probe"] and
              "https://127.0.0.1:%s/healthz" % port in command,
              "%s: %s does not fetch /healthz" % (where, probe_name))
    policy = [p for p in policies.values()
              if p["spec"]["podSelector"].get("matchLabels", {}).get("app") == APP]
    check(len(policy) == 1, where + ": no NetworkPolicy of its own")
    if policy:
        reached = set()
        for rule in policy[0]["spec"].get("egress", []):
            targets = rule.get("to")
            if not targets:
                check({p["port"] for p in rule.get("ports", [])} <= {53},
                      "%s may reach anything on %s" % (where, rule.get("ports")))
                continue
            for target in targets:
                reached.add(target.get("podSelector", {}).get("matchLabels", {}).get("app"))
        check(reached == {"personalization", "feedback-ingest"},
              "%s may reach %s; only personalization and feedback-ingest" % (where, sorted(reached)))


def main():
    ports = entrypoint_ports()
    with tempfile.TemporaryDirectory() as tmp:
        tree = os.path.join(tmp, "k8s")
        shutil.copytree(os.path.join(ROOT, "deploy", "k8s"), tree,
                        ignore=shutil.ignore_patterns("secrets"))
        overlays = sorted(os.listdir(os.path.join(tree, "overlays")))
        check(len(overlays) >= 2, "overlays: %s" % overlays)
        for overlay in overlays:
            directory = os.path.join(tree, "overlays", overlay)
            make_credentials(directory)
            render = subprocess.run(["kubectl", "kustomize", directory], capture_output=True, text=True)
            check(render.returncode == 0, "%s: kubectl kustomize failed: %s" % (overlay, render.stderr))
            if render.returncode != 0:
                continue
            documents = [d for d in yaml.safe_load_all(render.stdout) if d]
            check_overlay(overlay, documents, ports)
    for failure in failures:
        print("FAIL: " + failure)
    print("k8s checks: %d failures" % len(failures))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
