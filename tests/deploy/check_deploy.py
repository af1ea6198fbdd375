#!/usr/bin/env python3
"""Validates deploy/docker-compose.yml and docker/Dockerfile without a Docker
engine: the compose file must pass `docker-compose config`, point at real
Dockerfile stages, pass only flags the binaries accept, health-check with the
gRPC health service, and keep each SQLite file on a volume; the Dockerfile's
runtime stage must install every shared library the binaries load. Security:
every port serves TLS and checks tokens, services call each other with their
own certificate and token, every secret a service names is one it is granted
and one scripts/dev-certs writes, and the token-signing key reaches only the
job that issues the services' tokens. The caregiver web app keeps no data
and holds no identity: no volume, no client certificate, no token, no key
but its server certificate's."""
import json
import os
import re
import subprocess
import sys
import tempfile

import yaml

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
BIN = os.environ.get("TAACO_BIN_DIR", os.path.join(ROOT, "build", "bin"))
failures = []


def check(condition, message):
    if not condition:
        failures.append(message)


def dockerfile_stages(text):
    stages = {}
    current = None
    for line in text.splitlines():
        match = re.match(r"FROM\s+\S+(?:\s+AS\s+(\S+))?", line, re.I)
        if match:
            current = match.group(1) or "(unnamed)"
            stages[current] = []
        elif current:
            stages[current].append(line)
    return stages


def main():
    env = dict(os.environ, TAACO_DATA_DIR=os.environ.get("TAACO_DATA_DIR", "/tmp"))
    config = subprocess.run(
        ["docker-compose", "-f", os.path.join(ROOT, "deploy", "docker-compose.yml"), "config"],
        capture_output=True, text=True, env=env)
    check(config.returncode == 0, "docker-compose config failed: " + config.stderr)
    if config.returncode != 0:
        return
    compose = yaml.safe_load(config.stdout)
    dockerfile = open(os.path.join(ROOT, "docker", "Dockerfile")).read()
    stages = dockerfile_stages(dockerfile)
    binaries = {"concept-scoring": "taaco-concept-scoring",
                "personalization": "taaco-personalization",
                "feedback-ingest": "taaco-feedback-ingest"}
    token_job = "service-tokens"
    app = "caregiver-web"
    check(set(compose["services"]) == set(binaries) | {token_job, app},
          "services are %s" % sorted(compose["services"]))
    check_security(compose, binaries, token_job, dockerfile)
    check_app(compose.get("services", {}).get(app, {}), stages, app)
    ports = {}
    for name, service in compose["services"].items():
        if name in (token_job, app):
            continue
        target = service.get("build", {}).get("target")
        check(target in stages, "%s: build target %s is not a Dockerfile stage" % (name, target))
        stage = "\n".join(stages.get(target, []))
        entry = re.search(r'ENTRYPOINT \["(\S+)", "--listen=0.0.0.0:(\d+)", "--db=(\S+)"\]', stage)
        check(entry is not None, "%s: stage has no ENTRYPOINT with --listen and --db" % name)
        if not entry:
            continue
        binary, port, db = entry.groups()
        ports[name] = port
        check(binary == binaries[name], "%s runs %s" % (name, binary))
        check(os.path.dirname(db) == "/var/lib/taaco", "%s: db outside the volume" % name)
        mounts = [v.get("target") if isinstance(v, dict) else v.split(":")[1]
                  for v in service.get("volumes", [])]
        check("/var/lib/taaco" in mounts, "%s: no volume for its SQLite file" % name)
        health = service.get("healthcheck", {}).get("test", [])
        check("taaco-health-probe" in health and "127.0.0.1:" + port in health,
              "%s: health check %s does not probe port %s" % (name, health, port))
        probe_help = subprocess.run([os.path.join(BIN, "taaco-health-probe"), "--helpfull"],
                                    capture_output=True, text=True).stdout
        for argument in health:
            if argument.startswith("--"):
                flag = argument.split("=")[0].lstrip("-")
                check("--%s " % flag in probe_help or "--%s (" % flag in probe_help,
                      "%s: taaco-health-probe does not define --%s" % (name, flag))
        # Every flag passed must be one the binary defines.
        helpfull = subprocess.run([os.path.join(BIN, binary), "--helpfull"],
                                  capture_output=True, text=True).stdout
        for argument in service.get("command", []):
            flag = argument.split("=")[0].lstrip("-")
            check("--%s " % flag in helpfull or "--%s (" % flag in helpfull,
                  "%s: %s does not define --%s" % (name, binary, flag))
    # Cross-service addresses must use the other service's name and port.
    for name, service in compose["services"].items():
        for argument in service.get("command", []):
            match = re.match(r"--(\w+)_addr=([\w-]+):(\d+)", argument)
            if match:
                check(ports.get(match.group(2)) == match.group(3),
                      "%s: %s does not reach a service" % (name, argument))

    # Dockerfile lint: sources exist, apt is lean, images do not run as root,
    # and every binary an image runs is built.
    for source in re.findall(r"^COPY (?!--from)(\S+) ", dockerfile, re.M):
        check(os.path.exists(os.path.join(ROOT, source)), "COPY source %s missing" % source)
    for install in re.findall(r"apt-get install[^\n]*", dockerfile):
        check("--no-install-recommends" in install, "apt-get install without --no-install-recommends")
    check(dockerfile.count("rm -rf /var/lib/apt/lists/*") >= 2, "apt lists not removed")
    check("USER taaco" in "\n".join(stages.get("runtime", [])), "runtime stage runs as root")
    # What ships is what CI tests: the image is configured by the "ship"
    # preset, and the preset scripts/build (the README's test command) uses
    # differs from it only by building the tests and benchmarks too.
    check("cmake --preset ship" in dockerfile, "the Dockerfile does not configure with --preset ship")
    check(not re.search(r"cmake [^\n]*-D", dockerfile), "the Dockerfile adds CMake options to its preset")
    presets = {p["name"]: p for p in json.load(open(os.path.join(ROOT, "CMakePresets.json")))["configurePresets"]}
    release = presets.get("release", {})
    check(release.get("inherits") == "ship", "preset release does not inherit ship")
    check(set(release.get("cacheVariables", {})) <= {"TAACO_BUILD_TESTS", "TAACO_BUILD_BENCHMARKS"},
          "preset release changes more than the tests and benchmarks: %s" % release.get("cacheVariables"))
    check("cmake --preset release" in open(os.path.join(ROOT, "scripts", "build")).read(),
          "scripts/build does not configure with --preset release")
    built = re.search(r"--target \\\s*\n((?:.*\\\s*\n)*.*)", dockerfile)
    built_targets = set(built.group(1).replace("\\", " ").split()) if built else set()
    for binary in list(binaries.values()) + ["taaco-caregiver-web", "taaco-health-probe",
                                             "taaco-grpc-call", "taaco-admin"]:
        check(binary in built_targets, "%s is not built in the build stage" % binary)
    runtime_copies = "\n".join(l for l in stages.get("runtime", []) if l.startswith("COPY"))
    check("taaco-admin" in runtime_copies, "the runtime image lacks taaco-admin (the token job runs it)")
    check("--gid 10001" in "\n".join(stages.get("runtime", [])),
          "the runtime image's taaco group is not 10001 (what TAACO_CERT_GROUP documents)")

    # The runtime packages must provide every shared library the binaries
    # load (resolved through the packages' dependency closure).
    runtime = "\n".join(stages.get("runtime", []))
    packages = re.search(r"--no-install-recommends \\\s*\n(.*?)&&", runtime, re.S)
    wanted = set(packages.group(1).replace("\\", " ").split()) if packages else set()
    closure = subprocess.run(
        ["apt-cache", "depends", "--recurse", "--no-recommends", "--no-suggests",
         "--no-conflicts", "--no-breaks", "--no-replaces", "--no-enhances"] + sorted(wanted),
        capture_output=True, text=True).stdout
    provided = {line.strip().split(":")[0] for line in closure.splitlines()
                if line and not line.startswith(" ")}
    provided |= {"libc6", "libstdc++6", "libgcc-s1"}  # in every Debian image
    libraries = {}  # library path -> first binary needing it
    for binary in list(binaries.values()) + ["taaco-caregiver-web", "taaco-health-probe",
                                             "taaco-admin"]:
        ldd = subprocess.run(["ldd", os.path.join(BIN, binary)], capture_output=True, text=True)
        for line in ldd.stdout.splitlines():
            match = re.search(r"=> (/\S+)", line)
            if match:
                libraries.setdefault(match.group(1), binary)
    # One dpkg query for all of them (one per library takes a minute).
    paths = sorted(set(libraries) | {os.path.realpath(p) for p in libraries})
    owners = {}
    listing = subprocess.run(["dpkg", "-S"] + paths, capture_output=True, text=True).stdout
    for line in listing.splitlines():
        package, _, path = line.partition(": ")
        owners[path.strip()] = package.split(":")[0]
    for library, binary in sorted(libraries.items()):
        owner = owners.get(os.path.realpath(library)) or owners.get(library)
        check(owner in provided, "%s needs %s (package %s), not in the runtime image"
              % (binary, library, owner or "?"))


def check_app(service, stages, name):
    """The caregiver app: its stage runs it on the published port over TLS,
    it reaches personalization and feedback-ingest by name with the CA only,
    and it is granted nothing that could act as an identity."""
    stage = "\n".join(stages.get(service.get("build", {}).get("target"), []))
    entry = re.search(r'ENTRYPOINT \["taaco-caregiver-web", "--listen=0.0.0.0:(\d+)"\]', stage)
    check(entry is not None, "%s: its stage does not run taaco-caregiver-web on a port" % name)
    port = entry.group(1) if entry else "?"
    check(not service.get("volumes"), "%s keeps no data, yet has volumes" % name)
    flags = flag_values(service.get("command", []) or [])
    for flag in ("--tls_cert", "--tls_key", "--tls_ca"):
        check(flags.get(flag), "%s: no %s" % (name, flag))
    for flag in ("--tls_client_cert", "--tls_client_key", "--auth_token_file"):
        check(flag not in flags, "%s holds an identity of its own (%s)" % (name, flag))
    check(flags.get("--personalization_addr") == "personalization:50052" and
          flags.get("--feedback_addr") == "feedback-ingest:50053",
          "%s does not reach personalization and feedback-ingest by name" % name)
    granted = {entry if isinstance(entry, str) else entry.get("source")
               for entry in service.get("secrets", [])}
    check(granted == {"ca", "server_cert", "server_key"},
          "%s is granted %s; it needs only the CA and its server certificate" % (name, sorted(granted)))
    health = service.get("healthcheck", {}).get("test", [])
    check("taaco-health-probe" in health and
          "https://127.0.0.1:%s/healthz" % port in health,
          "%s: health check %s does not fetch /healthz on port %s" % (name, health, port))
    published = [str(p) for p in service.get("ports", [])]
    check(any(p.split("/")[0].endswith(":%s" % port) for p in published) or
          any(isinstance(p, dict) and str(p.get("target")) == port for p in service.get("ports", [])),
          "%s: port %s is not published" % (name, port))
    helpfull = subprocess.run([os.path.join(BIN, "taaco-caregiver-web"), "--helpfull"],
                              capture_output=True, text=True).stdout
    for flag in flags:
        check("%s " % flag in helpfull or "%s (" % flag in helpfull,
              "%s: taaco-caregiver-web does not define %s" % (name, flag))


def volume_mounts(service):
    """source -> target of a service's volumes, in either compose syntax."""
    mounts = {}
    for volume in service.get("volumes", []):
        if isinstance(volume, dict):
            mounts[volume.get("source")] = volume.get("target")
        else:
            parts = volume.split(":")
            if len(parts) >= 2:
                mounts[parts[0]] = parts[1]
    return mounts


def flag_values(arguments):
    values = {}
    for argument in arguments:
        if argument.startswith("--"):
            flag, _, value = argument.partition("=")
            values[flag] = value
    return values


def check_security(compose, binaries, token_job, dockerfile):
    text = open(os.path.join(ROOT, "deploy", "docker-compose.yml")).read()
    check("TAACO_CERT_GROUP=10001" in text,
          "the compose file does not say to run scripts/dev-certs with TAACO_CERT_GROUP=10001")
    defined = compose.get("secrets", {})
    # Every secret file is one scripts/dev-certs writes (same relative name).
    written = set()
    with tempfile.TemporaryDirectory() as folder:
        made = subprocess.run(["bash", os.path.join(ROOT, "scripts", "dev-certs"), folder],
                              capture_output=True, text=True)
        check(made.returncode == 0, "scripts/dev-certs failed: " + made.stderr)
        for base, _, files in os.walk(folder):
            for f in files:
                written.add(os.path.relpath(os.path.join(base, f), folder))
    secrets_dir = os.path.join(ROOT, "deploy", "secrets")
    for name, secret in defined.items():
        relative = os.path.relpath(secret.get("file", ""), secrets_dir)
        check(relative in written, "secret %s: %s is not a file scripts/dev-certs writes" % (name, relative))
    for name, service in compose["services"].items():
        granted = set()
        for entry in service.get("secrets", []):
            granted.add(entry if isinstance(entry, str) else entry.get("source"))
        check(granted <= set(defined), "%s: undefined secrets %s" % (name, sorted(granted - set(defined))))
        if name != token_job:
            check("auth_private_key" not in granted,
                  "%s holds the token-signing key; only %s may" % (name, token_job))
        used = re.findall(r"/run/secrets/(\w+)",
                          " ".join(service.get("command", []) or []) + " " +
                          " ".join(service.get("healthcheck", {}).get("test", []) or []))
        for secret in used:
            check(secret in granted, "%s: uses /run/secrets/%s without being granted it" % (name, secret))
    # The token job: signs with the private key, writes one token per
    # calling service into the volume the services read.
    job = compose["services"].get(token_job, {})
    script = " ".join(job.get("command", []) or [])
    check("taaco-admin token" in script and "--role=service" in script,
          "%s does not issue service tokens with taaco-admin" % token_job)
    loop = re.search(r"for \w+ in ([^;]+);", script)
    issued = set(loop.group(1).split()) if loop else set()
    job_mounts = volume_mounts(job)
    for name, binary in binaries.items():
        service = compose["services"].get(name, {})
        flags = flag_values(service.get("command", []) or [])
        for flag in ("--tls_cert", "--tls_key", "--tls_client_ca", "--auth_public_key"):
            check(flags.get(flag), "%s: no %s (every port serves TLS and checks tokens)" % (name, flag))
        check(not "--allow_insecure" in flags, "%s runs with --allow_insecure" % name)
        if flags.get("--tls_client_auth") == "require":
            health = service.get("healthcheck", {}).get("test", [])
            check(any(a.startswith("--tls_client_cert=") for a in health),
                  "%s requires client certificates but its probe shows none" % name)
        if not any(flag.endswith("_addr") for flag in flags):
            continue
        for flag in ("--tls_ca", "--tls_client_cert", "--tls_client_key", "--auth_token_file"):
            check(flags.get(flag), "%s calls other services without %s" % (name, flag))
        token_file = flags.get("--auth_token_file", "")
        check(os.path.basename(token_file) == name + ".token" and name in issued,
              "%s: %s is not a token %s issues" % (name, token_file, token_job))
        mounts = volume_mounts(service)
        check(mounts.get("service-tokens") == os.path.dirname(token_file) ==
              job_mounts.get("service-tokens"),
              "%s: its token file is not on the volume %s writes" % (name, token_job))


main()
for failure in failures:
    print("FAIL:", failure)
print("deploy checks: %d failures" % len(failures))
sys.exit(1 if failures else 0)
