"""The Docker image (issue #14): it serves the dashboard, not "The dashboard is not installed".

The service looks for the dashboard in ``web/`` and for the shipped missions in ``missions/`` beside its package
directory, as in a checkout (``groundstation/web_assets.py``, ``io/profiles.py``, ``commands/demo.py``); the wheel
carries neither. Two tiers:

- everywhere, without Docker: ``docker/Dockerfile`` is read and checked against the code. Every file the service
  needs at run time (``web_assets.REQUIRED_FILES``, the missions the CLI reads, the configuration ``CMD`` names)
  must be provided in the final stage where the code looks for it: copied from the build context (the path
  exists in the repository and ``.dockerignore`` lets it in), or from another stage that copies it or builds it
  (``npm ci``, as ``make web``, for ``node_modules/``). The package must be installed editable from the directory
  holding ``groundstation/``; ``docker/compose.yaml`` and ``docker/groundstation.toml`` must agree with the image.
  Each rule has a self-test on a planted defect (the COPY removed, no ``npm ci``, a regular install ...).
- where a Docker daemon answers (``docker info``): the image is built and run, and ``GET /`` and
  ``/api/health`` are asked of it over a published loopback port.
"""

from __future__ import annotations

import http.client
import json
import posixpath
import re
import shlex
import shutil
import subprocess
import time
import tomllib
import urllib.error
import urllib.request
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import yaml

from groundstation.commands.demo import DEMO_SPILL
from groundstation.errors import InputError
from groundstation.io.profiles import DEFAULT_PROFILES_PATH
from groundstation.service.config import load_config
from groundstation.web_assets import REQUIRED_FILES, web_root

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "groundstation"
DOCKERFILE = ROOT / "docker" / "Dockerfile"
DOCKERIGNORE = ROOT / ".dockerignore"
COMPOSE = ROOT / "docker" / "compose.yaml"


# ---------------------------------------------------------------------------------------------- the Dockerfile
@dataclass(frozen=True)
class Instruction:
    op: str
    args: str
    line: int


@dataclass
class Stage:
    base: str
    name: str | None
    instructions: list[Instruction] = field(default_factory=list)

    @property
    def label(self) -> str:
        return f"stage {self.name or self.base!r}"


def parse_dockerfile(text: str) -> list[Stage]:
    """The stages of a Dockerfile: its instructions with line continuations joined and comments dropped."""
    stages: list[Stage] = []
    pending, start = "", 0
    for number, raw in enumerate(text.splitlines(), 1):
        stripped = raw.strip()
        if not stripped or stripped.startswith("#"):
            continue                                   # also inside a continuation, as Docker reads it
        if not pending:
            start = number
        if stripped.endswith("\\"):
            pending += raw.rstrip()[:-1]
            continue
        logical, pending = pending + raw, ""
        op, _, args = logical.strip().partition(" ")
        op, args = op.upper(), args.strip()
        if op == "FROM":
            words = args.split()
            words = [w for w in words if not w.startswith("--")]
            name = words[2] if len(words) >= 3 and words[1].lower() == "as" else None
            stages.append(Stage(words[0], name))
        elif stages:
            stages[-1].instructions.append(Instruction(op, args, start))
    return stages


def words_of(args: str) -> list[str]:
    """The arguments of an instruction in exec (JSON) or shell form."""
    if args.startswith("["):
        return list(json.loads(args))
    return shlex.split(args)


@dataclass(frozen=True)
class Copy:
    sources: tuple[str, ...]
    dest: str          # absolute, as written (a trailing "/" kept)
    from_stage: str | None
    line: int

    def landing(self, source: str) -> str:
        """Where ``source`` (or, for a directory, its contents) lands in the image."""
        if len(self.sources) > 1 or (self.dest.endswith("/") and Path(source).suffix):
            return posixpath.normpath(posixpath.join(self.dest, posixpath.basename(source.rstrip("/"))))
        return posixpath.normpath(self.dest)


@dataclass(frozen=True)
class Step:
    """One instruction with the working directory it runs in."""
    instruction: Instruction
    workdir: str
    copy: Copy | None = None


def steps(stage: Stage) -> list[Step]:
    workdir, out = "/", []
    for ins in stage.instructions:
        if ins.op == "WORKDIR":
            workdir = posixpath.normpath(posixpath.join(workdir, ins.args))
        copy = None
        if ins.op in ("COPY", "ADD"):
            words = words_of(ins.args)
            flags = [w for w in words if w.startswith("--")]
            paths = [w for w in words if not w.startswith("--")]
            from_stage = next((f.split("=", 1)[1] for f in flags if f.startswith("--from=")), None)
            dest = paths[-1] if paths[-1].startswith("/") else posixpath.join(workdir, paths[-1])
            copy = Copy(tuple(paths[:-1]), dest + ("/" if paths[-1].endswith("/") else ""), from_stage, ins.line)
        out.append(Step(ins, workdir, copy))
    return out


def context_path(source: str) -> str:
    """A COPY source as a path relative to the build context (``./web/`` -> ``web``)."""
    return posixpath.normpath(source.lstrip("/")).removeprefix("./") if source not in (".", "./") else "."


# ------------------------------------------------------------------------------------------- the .dockerignore
def _pattern_regex(pattern: str) -> re.Pattern[str]:
    out, i = "", 0
    while i < len(pattern):
        if pattern.startswith("**/", i):
            out, i = out + "(?:.*/)?", i + 3
        elif pattern.startswith("**", i):
            out, i = out + ".*", i + 2
        else:
            c = pattern[i]
            out += "[^/]*" if c == "*" else "[^/]" if c == "?" else re.escape(c)
            i += 1
    return re.compile(out)


def ignore_rules(text: str) -> list[tuple[bool, re.Pattern[str]]]:
    rules = []
    for raw in text.splitlines():
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        keep = line.startswith("!")
        line = posixpath.normpath(line.lstrip("!").strip().lstrip("/"))
        rules.append((keep, _pattern_regex(line)))
    return rules


def ignored(path: str, rules: list[tuple[bool, re.Pattern[str]]]) -> bool:
    """Docker's rule: the last pattern matching the path or one of its parent directories decides."""
    parts = path.split("/")
    candidates = ["/".join(parts[:n]) for n in range(1, len(parts) + 1)]
    verdict = False
    for keep, regex in rules:
        if any(regex.fullmatch(c) for c in candidates):
            verdict = not keep
    return verdict


# ------------------------------------------------------------------------------ what the image must provide
def default_web_root() -> Path:
    """Where ``web_root()`` looks without ``GROUNDSTATION_WEB_ROOT`` (beside the package directory)."""
    expected = PACKAGE.parent / "web"
    try:
        found = web_root({})
    except InputError as exc:              # a checkout without `make web`: the message names the place looked at
        assert str(expected) in str(exc), f"web_assets.web_root() no longer looks in {expected}: {exc}"
        return expected
    assert found == expected, f"web_assets.web_root() looks in {found}, not {expected}"
    return found


def needed_at_run_time() -> list[tuple[str, str]]:
    """(what, path relative to the directory holding ``groundstation/``) the service and the CLI read."""
    web = default_web_root().relative_to(PACKAGE.parent).as_posix()
    need = [(f"the dashboard ({web}/{rel})", f"{web}/{rel}") for rel in REQUIRED_FILES]
    for what, path in (("the vehicle profiles", DEFAULT_PROFILES_PATH), ("the demo's slick", DEMO_SPILL)):
        need.append((f"{what} ({path.relative_to(PACKAGE.parent).as_posix()})",
                     path.relative_to(PACKAGE.parent).as_posix()))
    return need


class Image:
    """A Dockerfile's stages, answering where a file in a stage comes from."""

    def __init__(self, dockerfile: str, dockerignore: str, root: Path = ROOT) -> None:
        self.stages = parse_dockerfile(dockerfile)
        self.rules = ignore_rules(dockerignore)
        self.root = root

    def stage(self, ref: str) -> Stage | None:
        return next((s for i, s in enumerate(self.stages) if s.name == ref or str(i) == ref), None)

    def origin(self, stage: Stage, path: str, depth: int = 0) -> str | None:
        """None when ``path`` is provided in ``stage``, else why not."""
        why = []
        for step in reversed(steps(stage)):
            if step.copy is not None:
                for source in step.copy.sources:
                    land = step.copy.landing(source)
                    if path != land and not path.startswith(land.rstrip("/") + "/"):
                        continue
                    rest = path[len(land):].lstrip("/")
                    if step.copy.from_stage is None:
                        repo = posixpath.normpath(posixpath.join(context_path(source), rest)) if rest \
                            else context_path(source)
                        if not (self.root / repo).exists():
                            why.append(f"line {step.copy.line} copies {repo}, which is not in the repository")
                        elif ignored(repo, self.rules):
                            why.append(f"line {step.copy.line} copies {repo}, which .dockerignore leaves out")
                        else:
                            return None
                    else:
                        other = self.stage(step.copy.from_stage)
                        if other is None or depth > 5:
                            why.append(f"line {step.copy.line} copies from an unknown stage {step.copy.from_stage}")
                            continue
                        inner = posixpath.join(source, rest) if rest else source
                        reason = self.origin(other, inner, depth + 1)
                        if reason is None:
                            return None
                        why.append(f"{other.label}: {reason}")
            elif step.instruction.op == "RUN" and re.search(r"\bnpm ci\b", step.instruction.args):
                modules = posixpath.join(step.workdir, "node_modules") + "/"
                if path.startswith(modules):
                    parts = path[len(modules):].split("/")
                    package = "/".join(parts[:2] if parts[0].startswith("@") else parts[:1])   # @scope/name
                    reason = self.npm_provides(stage, step, package)
                    if reason is None:
                        return None
                    why.append(reason)
        return "; ".join(why) or f"nothing in {stage.label} copies or builds {path}"

    def npm_provides(self, stage: Stage, npm: Step, package: str) -> str | None:
        """None when the ``npm ci`` step installs ``package``: its lock file is there first and locks it."""
        lock_path = posixpath.join(npm.workdir, "package-lock.json")
        earlier = Stage(stage.base, stage.name, stage.instructions[: stage.instructions.index(npm.instruction)])
        for name in ("package.json", "package-lock.json"):
            reason = self.origin(earlier, posixpath.join(npm.workdir, name))
            if reason is not None:
                return f"line {npm.instruction.line} runs npm ci in {npm.workdir} without its {name} ({reason})"
        lock_source = next((context_path(src) if s.copy.landing(src) == lock_path
                            else posixpath.join(context_path(src), "package-lock.json")
                            for s in steps(earlier) if s.copy and s.copy.from_stage is None
                            for src in s.copy.sources if s.copy.landing(src) in (npm.workdir, lock_path)), None)
        if lock_source is None:
            return f"line {npm.instruction.line} runs npm ci on a lock file that is not from the repository"
        locked = json.loads((self.root / lock_source).read_text()).get("packages", {})
        if f"node_modules/{package}" not in locked:
            return f"{lock_source} does not lock {package}: npm ci at line {npm.instruction.line} does not install it"
        return None

    def problems(self) -> list[str]:
        if not self.stages:
            return ["the Dockerfile has no FROM"]
        final = self.stages[-1]
        final_steps = steps(final)
        package = next((s.copy.landing(src) for s in final_steps if s.copy and s.copy.from_stage is None
                        for src in s.copy.sources if context_path(src) == "groundstation"), None)
        if package is None:
            return ["the final stage does not copy groundstation/ from the build context"]
        home = posixpath.dirname(package)
        found = []
        installs = [s for s in final_steps if s.instruction.op == "RUN" and "pip install" in s.instruction.args]
        editable = [s for s in installs
                    if (m := re.search(r"(?:^|\s)(?:-e|--editable)[ =](\S+)", s.instruction.args))
                    and posixpath.normpath(posixpath.join(s.workdir, m.group(1))) == home]
        if not editable:
            found.append(f"the final stage does not install the package editable from {home} (pip install -e {home}):"
                         f" installed from a wheel it looks for web/ and missions/ in site-packages")
        for what, rel in [("the package's pyproject.toml", "pyproject.toml"),
                          ("the package's readme", "README.md"), *needed_at_run_time()]:
            reason = self.origin(final, posixpath.join(home, rel))
            if reason is not None:
                found.append(f"{what} is not at {posixpath.join(home, rel)} in the image: {reason}")
        cmd = next((words_of(s.instruction.args) for s in reversed(final_steps) if s.instruction.op == "CMD"), [])
        if "--config" in cmd:
            config = cmd[cmd.index("--config") + 1]
            reason = self.origin(final, config)
            if reason is not None:
                found.append(f"the configuration CMD names ({config}) is not in the image: {reason}")
        found += self.host_node_modules()
        return found

    def host_node_modules(self) -> list[str]:
        """A COPY of the checkout's web/ into a directory where npm ci ran must not bring the host's node_modules."""
        found = []
        for stage in self.stages:
            npm_dirs = {s.workdir for s in steps(stage)
                        if s.instruction.op == "RUN" and re.search(r"\bnpm ci\b", s.instruction.args)}
            for s in steps(stage):
                for src in s.copy.sources if s.copy and s.copy.from_stage is None else ():
                    modules = posixpath.join(context_path(src), "node_modules")
                    if (s.copy.landing(src) in npm_dirs and (self.root / context_path(src)).is_dir()
                            and not ignored(modules, self.rules)):
                        found.append(f"line {s.copy.line} would copy a host {modules} over the image's own npm ci;"
                                     f" leave it out in .dockerignore")
        return found


def _without(line_start: str) -> Callable[[str], str]:
    def edit(text: str) -> str:
        lines = text.splitlines()
        kept = [line for line in lines if not line.startswith(line_start)]
        assert len(kept) == len(lines) - 1, f"no single line starts with {line_start!r}"
        return "\n".join(kept) + "\n"
    return edit


def _replace(old: str, new: str) -> Callable[[str], str]:
    def edit(text: str) -> str:
        assert text.count(old) == 1, f"{old!r} is not in the file once"
        return text.replace(old, new)
    return edit


def test_the_dockerfile_provides_what_the_service_reads() -> None:
    image = Image(DOCKERFILE.read_text(), DOCKERIGNORE.read_text())
    assert image.problems() == []
    assert [s.base.split(":")[0] for s in image.stages] == ["node", "python"]


def _checkout(root: Path, node_modules: bool) -> Path:
    """The files the build context takes, as a checkout before (``node_modules=False``) or after ``make web``."""
    for name in ("pyproject.toml", "README.md", "LICENSE", "groundstation", "missions", "docker"):
        (root / name).symlink_to(ROOT / name)
    shutil.copytree(ROOT / "web", root / "web", ignore=shutil.ignore_patterns("node_modules"))
    if node_modules:
        leaflet = root / "web" / "node_modules" / "leaflet" / "dist" / "leaflet.js"
        leaflet.parent.mkdir(parents=True)
        leaflet.write_text("/* a host copy */")
    return root


@pytest.mark.parametrize("node_modules", [False, True], ids=["fresh clone", "after make web"])
def test_the_checkout_state_changes_nothing(tmp_path: Path, node_modules: bool) -> None:
    """With or without the checkout's own web/node_modules, the image takes the one its npm ci built."""
    root = _checkout(tmp_path, node_modules)
    assert Image(DOCKERFILE.read_text(), DOCKERIGNORE.read_text(), root=root).problems() == []
    problems = Image(_without("RUN npm ci")(DOCKERFILE.read_text()), DOCKERIGNORE.read_text(), root=root).problems()
    assert any("the dashboard (web/node_modules/leaflet/dist/leaflet.js) is not at" in p for p in problems)
    let_in = Image(DOCKERFILE.read_text(), _without("web/node_modules/")(DOCKERIGNORE.read_text()), root=root)
    # a fresh clone too: the same context brings a host node_modules once someone runs `make web`
    assert any("would copy a host web/node_modules over" in p for p in let_in.problems())


def test_a_lock_file_without_leaflet_is_found(tmp_path: Path) -> None:
    root = _checkout(tmp_path, node_modules=False)
    lock = json.loads((root / "web" / "package-lock.json").read_text())
    lock["packages"] = {k: v for k, v in lock["packages"].items() if "leaflet" not in k}
    (root / "web" / "package-lock.json").write_text(json.dumps(lock))
    problems = Image(DOCKERFILE.read_text(), DOCKERIGNORE.read_text(), root=root).problems()
    assert any("web/package-lock.json does not lock leaflet" in p for p in problems), problems


def test_what_is_needed_is_what_the_code_reads() -> None:
    need = dict(needed_at_run_time())
    assert set(need.values()) >= {"web/index.html", "web/src/main.js", "web/node_modules/leaflet/dist/leaflet.js",
                                  "missions/vehicles.json", "missions/thesis-blob.geojson"}
    for rel in need.values():          # the repository holds all but what npm ci installs
        assert (ROOT / rel).is_file() or "/node_modules/" in rel, rel


PLANTED_DOCKERFILE = [
    ("no web COPY", _without("COPY --from=web"), "the dashboard (web/index.html) is not at /app/web/index.html"),
    ("no missions COPY", _without("COPY missions"), "the vehicle profiles (missions/vehicles.json) is not at"),
    ("no npm ci", _without("RUN npm ci"), "the dashboard (web/node_modules/leaflet/dist/leaflet.js) is not at"),
    ("lock file not copied first", _without("COPY web/package.json"), "runs npm ci in /src/web without its"),
    ("web copied from the context", _replace("COPY --from=web /src/web ./web", "COPY web ./web"),
     "the dashboard (web/node_modules/leaflet/dist/leaflet.js) is not at /app/web/"),
    ("a regular install", _replace("pip install --no-cache-dir -e /app", "pip install --no-cache-dir /app"),
     "does not install the package editable from /app"),
    ("no default configuration", _without("COPY docker/groundstation.toml"),
     "the configuration CMD names (/config/groundstation.toml) is not in the image"),
]


@pytest.mark.parametrize(("defect", "edit", "problem"), PLANTED_DOCKERFILE, ids=[p[0] for p in PLANTED_DOCKERFILE])
def test_a_planted_dockerfile_defect_is_found(defect: str, edit: Callable[[str], str], problem: str) -> None:
    problems = Image(edit(DOCKERFILE.read_text()), DOCKERIGNORE.read_text()).problems()
    assert any(problem in p for p in problems), problems


PLANTED_IGNORE = [
    ("missions left out", _without("!missions/"), "missions/vehicles.json, which .dockerignore leaves out"),
    ("host node_modules let in", _without("web/node_modules/"), "would copy a host web/node_modules over"),
    ("web sources left out", _replace("!web/", "!web/package*.json"), "web/index.html, which .dockerignore leaves"),
]


@pytest.mark.parametrize(("defect", "edit", "problem"), PLANTED_IGNORE, ids=[p[0] for p in PLANTED_IGNORE])
def test_a_planted_dockerignore_defect_is_found(defect: str, edit: Callable[[str], str], problem: str) -> None:
    problems = Image(DOCKERFILE.read_text(), edit(DOCKERIGNORE.read_text())).problems()
    assert any(problem in p for p in problems), problems


def test_dockerignore_reads_as_docker_does() -> None:
    rules = ignore_rules("*\n!groundstation/\n!docker/a.toml\nweb/node_modules\n**/__pycache__/\n")
    assert not ignored("groundstation/service/app.py", rules)
    assert ignored("groundstation/service/__pycache__/app.cpython-311.pyc", rules)
    assert ignored(".venv/bin/python", rules) and ignored("docker/b.toml", rules)
    assert not ignored("docker/a.toml", rules)
    assert ignored("web/node_modules/leaflet/dist/leaflet.js", ignore_rules("*\n!web\nweb/node_modules"))
    assert not ignored("web/node_modules/leaflet/dist/leaflet.js", ignore_rules("*\nweb/node_modules\n!web"))


# --------------------------------------------------------------------------------- compose and configuration
def test_compose_and_config_agree_with_the_image() -> None:
    final = steps(parse_dockerfile(DOCKERFILE.read_text())[-1])
    cmd = next(words_of(s.instruction.args) for s in reversed(final) if s.instruction.op == "CMD")
    env = dict(w.split("=", 1) for s in final if s.instruction.op == "ENV" for w in shlex.split(s.instruction.args))
    exposed = [s.instruction.args for s in final if s.instruction.op == "EXPOSE"]
    port = cmd[cmd.index("--port") + 1]
    config_path = cmd[cmd.index("--config") + 1]

    service = yaml.safe_load(COMPOSE.read_text())["services"]["groundstation"]
    context = (COMPOSE.parent / service["build"]["context"]).resolve()
    assert context == ROOT and (context / service["build"]["dockerfile"]).resolve() == DOCKERFILE
    binds = dict(v.split(":")[:2] for v in service["volumes"])
    toml_source = {target: source for source, target in binds.items()}[config_path]
    assert (COMPOSE.parent / toml_source).resolve() == ROOT / "docker" / "groundstation.toml"
    assert binds["data"] == env["GROUNDSTATION_DATA_DIR"]
    assert service["ports"] == [f"127.0.0.1:{port}:{port}"] and exposed == [port]  # loopback only

    toml = tomllib.loads((ROOT / "docker" / "groundstation.toml").read_text())
    assert str(toml["port"]) == port and toml["data_dir"] == env["GROUNDSTATION_DATA_DIR"]
    config = load_config(ROOT / "docker" / "groundstation.toml", env={})      # the service's own reader
    assert [v.vehicle_id for v in config.vehicles] == ["uav1"]


# ------------------------------------------------------------------------------------- the image, for real
def docker_missing() -> str | None:
    """Why no image can be built here, or None when a Docker daemon answers."""
    if shutil.which("docker") is None:
        return "the docker command is not installed"
    try:
        info = subprocess.run(["docker", "info", "--format", "{{.ServerVersion}}"], capture_output=True, text=True,
                              timeout=120)
    except subprocess.TimeoutExpired:
        return "`docker info` did not answer within 120 s"
    if info.returncode != 0:
        lines = [line for line in (info.stderr + info.stdout).splitlines() if line.strip()]
        return lines[-1].strip() if lines else f"`docker info` exited {info.returncode}"
    return None


def _docker(*args: str, timeout_s: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["docker", *args], capture_output=True, text=True, timeout=timeout_s, cwd=ROOT)


@pytest.fixture(scope="module")
def image(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    reason = docker_missing()
    if reason is not None:
        pytest.skip(f"no Docker daemon: {reason}")
    tag = f"groundstation-test:{time.time_ns()}"
    log = tmp_path_factory.mktemp("docker") / "build.log"
    with log.open("w") as out:                         # the first build fetches the base images and wheels
        built = subprocess.run(["docker", "build", "-f", str(DOCKERFILE), "-t", tag, str(ROOT)], cwd=ROOT,
                               stdout=out, stderr=subprocess.STDOUT, timeout=3000)
    assert built.returncode == 0, f"docker build failed ({log}):\n{log.read_text()[-4000:]}"
    yield tag
    _docker("image", "rm", "-f", tag)


def _get(url: str) -> tuple[int, str]:
    try:
        with urllib.request.urlopen(url, timeout=10) as answer:
            return answer.status, answer.read().decode()
    except urllib.error.HTTPError as exc:
        return exc.code, exc.read().decode()


@pytest.mark.slow
@pytest.mark.timeout(3600)
def test_the_image_serves_the_dashboard(image: str) -> None:
    run = _docker("run", "-d", "-p", "127.0.0.1::8080", image)
    assert run.returncode == 0, run.stderr
    container = run.stdout.strip()
    try:
        port = _docker("port", container, "8080/tcp").stdout.split()[0].rpartition(":")[2]
        base = f"http://127.0.0.1:{port}"
        deadline = time.monotonic() + 600              # only a guard against a hang, not a start-up target
        health: tuple[int, str] = (0, "")
        while time.monotonic() < deadline:
            try:
                health = _get(f"{base}/api/health")
                break
            except (urllib.error.URLError, http.client.HTTPException, ConnectionError, TimeoutError):
                running = _docker("inspect", "-f", "{{.State.Running}}", container).stdout.strip()
                assert running == "true", f"the container stopped:\n{_docker('logs', container).stderr[-4000:]}"
                time.sleep(1)
        logs = _docker("logs", container)
        assert health[0] == 200, f"/api/health: {health}\n{logs.stdout[-2000:]}{logs.stderr[-4000:]}"
        assert json.loads(health[1])["status"] == "ok"
        status, page = _get(f"{base}/")
        assert status == 200 and "not installed" not in page, page[:500]
        assert "<title>Oil-spill ground station</title>" in page and 'src="src/main.js"' in page
        status, leaflet = _get(f"{base}/node_modules/leaflet/dist/leaflet.js")
        assert status == 200 and "Leaflet" in leaflet[:2000]
        assert "New API token" in logs.stdout + logs.stderr        # the README's "printed once in the log"
    finally:
        _docker("rm", "-f", container)


@pytest.mark.slow
@pytest.mark.timeout(3600)
def test_the_cli_in_the_image_finds_the_missions(image: str) -> None:
    checked = _docker("run", "--rm", image, "python", "docker/selfcheck.py", timeout_s=600)
    assert checked.returncode == 0, checked.stderr
    assert "dashboard at /app/web, missions at /app/missions" in checked.stdout
