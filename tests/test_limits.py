"""What this process may use: memory and CPU limits read from fake cgroup v1 and v2 trees,
resource limits in a child process, and the refusal line that names the limit."""

import re
import resource
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from natural_control.infra import limits
from natural_control.infra.errors import InputError
from natural_control.infra.limits import Limit, cgroup_memory, cpu_budget, cpu_quota, memory_budget
from natural_control.infra.resources import Needs

GB = 10**9


def tree(root: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root


def v2(root: Path, group: str = "/slurm/job_1", **extra: str) -> Path:
    """A cgroup v2 tree: the job's group limited to 4 GB with 1.5 GB charged, 0.5 GB of it inactive
    file cache; its parent limited to 16 GB."""
    base = f"sys/fs/cgroup{group}"
    return tree(
        root,
        {
            "proc/self/cgroup": f"0::{group}\n",
            "proc/meminfo": "MemTotal: 25000000 kB\nMemAvailable: 24000000 kB\n",
            f"{base}/memory.max": f"{4 * GB}\n",
            f"{base}/memory.current": f"{int(1.5 * GB)}\n",
            f"{base}/memory.stat": f"anon 1000000000\ninactive_file {GB // 2}\nactive_file 0\n",
            "sys/fs/cgroup/slurm/memory.max": f"{16 * GB}\n",
            "sys/fs/cgroup/slurm/memory.current": f"{2 * GB}\n",
            "sys/fs/cgroup/memory.max": "max\n",
            **extra,
        },
    )


def v1(root: Path, limit: int = 4 * GB) -> Path:
    group = "/docker/abc"
    return tree(
        root,
        {
            "proc/self/cgroup": f"12:cpu,cpuacct:{group}\n4:memory:{group}\n0::/\n",
            "proc/meminfo": "MemAvailable: 24000000 kB\n",
            f"sys/fs/cgroup/memory{group}/memory.limit_in_bytes": f"{limit}\n",
            f"sys/fs/cgroup/memory{group}/memory.usage_in_bytes": f"{GB}\n",
            f"sys/fs/cgroup/memory{group}/memory.stat": "cache 0\ntotal_inactive_file 0\n",
            "sys/fs/cgroup/memory/memory.limit_in_bytes": "9223372036854771712\n",  # v1's "no limit"
            f"sys/fs/cgroup/cpu,cpuacct{group}/cpu.cfs_quota_us": "150000\n",
            f"sys/fs/cgroup/cpu,cpuacct{group}/cpu.cfs_period_us": "100000\n",
        },
    )


def test_cgroup_v2_budget_is_the_limit_minus_the_use_without_inactive_cache(tmp_path):
    got = cgroup_memory(v2(tmp_path))
    assert got == Limit(4 * GB - GB, "this job's memory limit (cgroup)", 4 * GB)
    assert memory_budget(tmp_path) == got  # less than the host's 24 GB


def test_a_parent_group_with_less_room_sets_the_budget(tmp_path):
    v2(tmp_path, **{"sys/fs/cgroup/slurm/memory.current": f"{int(15.5 * GB)}\n"})
    assert cgroup_memory(tmp_path).amount == GB // 2 and cgroup_memory(tmp_path).total == 16 * GB


def test_cgroup_v1_budget_and_cpu_quota(tmp_path):
    v1(tmp_path)
    assert memory_budget(tmp_path) == Limit(3 * GB, "this job's memory limit (cgroup)", 4 * GB)
    assert cpu_quota(tmp_path) == Limit(2, "the cgroup CPU quota", 2)  # 1.5 CPUs rounded up


def test_no_limit_anywhere_leaves_the_host_memory(tmp_path):
    v1(tmp_path, limit=9223372036854771712)
    assert cgroup_memory(tmp_path) is None
    assert memory_budget(tmp_path) == Limit(24000000 * 1024, "this machine's free memory")


def test_cgroup_v2_cpu_max_limits_the_cpus_below_the_affinity(tmp_path, monkeypatch):
    v2(tmp_path, **{"sys/fs/cgroup/slurm/job_1/cpu.max": "100000 100000\n"})
    monkeypatch.setattr(limits.os, "sched_getaffinity", lambda pid: {0, 1, 2, 3})
    assert cpu_budget(tmp_path) == Limit(1, "the cgroup CPU quota", 1)
    (tmp_path / "sys/fs/cgroup/slurm/job_1/cpu.max").write_text("max 100000\n")
    assert cpu_budget(tmp_path) == Limit(4, "the CPU affinity of this process")


@pytest.mark.parametrize(
    "files",
    [
        {"sys/fs/cgroup/slurm/job_1/cpu.max": "lots 100000\n"},
        {"sys/fs/cgroup/slurm/job_1/cpu.max": "100000 0\n"},
        {"sys/fs/cgroup/cpu,cpuacct/docker/abc/cpu.cfs_quota_us": "-1\n"},
        {"sys/fs/cgroup/cpu,cpuacct/docker/abc/cpu.cfs_quota_us": "\x00\x01\n"},
    ],
)
def test_an_unreadable_or_absent_cpu_quota_counts_as_none(tmp_path, files):
    v1(tmp_path) if "cpuacct" in next(iter(files)) else v2(tmp_path)
    tree(tmp_path, files)
    assert cpu_quota(tmp_path) is None


def test_the_refusal_names_the_cgroup_limit(tmp_path, monkeypatch):
    v2(tmp_path)
    monkeypatch.setattr("natural_control.infra.resources.memory_budget", lambda: memory_budget(tmp_path))
    with pytest.raises(InputError) as error:
        Needs(int(9.9 * GB)).check("a run")
    assert str(error.value) == (
        "a run needs about 9.9 GB of memory; this job's memory limit (cgroup) is 4 GB, with 3 GB left "
        "(ask for less, or use --force to try anyway)."
    )


CHILD = textwrap.dedent(
    """
    import resource, sys
    resource.setrlimit(resource.RLIMIT_AS, (3 * 10**9, resource.RLIM_INFINITY))
    from natural_control.cli import main
    sys.exit(main(["run", "all-initial-states", "--scale", "paper", "--out", sys.argv[1], "--no-progress"]))
    """
)


def test_a_paper_run_under_an_address_space_limit_is_refused_in_one_line(tmp_path):
    out = tmp_path / "out"
    result = subprocess.run(
        [sys.executable, "-c", CHILD, str(out)], capture_output=True, text=True, timeout=300, check=False
    )
    assert result.returncode == 2, result.stderr
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    assert "this process's address-space limit (ulimit -v) is 3 GB" in result.stderr
    assert re.search(r"needs about [\d.]+ GB of memory", result.stderr)
    assert not out.exists() or not any(out.iterdir())


def test_the_readers_of_this_process_agree_with_the_kernel(monkeypatch):
    soft = resource.getrlimit(resource.RLIMIT_AS)[0]
    rlimit = limits.rlimit_memory()
    assert (rlimit is None) == (soft == resource.RLIM_INFINITY)
    host = limits.host_memory()  # one reading: free memory moves between two
    monkeypatch.setattr(limits, "host_memory", lambda root: host)
    assert memory_budget().amount <= host.amount


def info(*args: str, env: dict | None = None, prefix: tuple[str, ...] = ()) -> subprocess.CompletedProcess:
    clean = {k: v for k, v in __import__("os").environ.items() if k not in limits.BLAS_VARIABLES}
    command = [*prefix, sys.executable, "-m", "natural_control.cli", "info", *args]
    return subprocess.run(command, capture_output=True, text=True, env={**clean, **(env or {})}, check=True)


def blas_counts(facts: dict) -> set[int]:
    return {lib["num_threads"] for lib in facts["blas"] if lib["internal_api"] in ("openblas", "mkl", "blis")}


@pytest.mark.skipif(not Path("/usr/bin/taskset").exists(), reason="needs taskset")
def test_info_under_taskset_sees_one_cpu_and_blas_follows_unless_the_user_set_it():
    import json

    one = json.loads(info("--json", prefix=("taskset", "-c", "0")).stdout)
    assert one["cpus"]["usable"] == 1 and one["cpus"]["set_by"] == "the CPU affinity of this process"
    assert blas_counts(one) == {1}
    assert ": 1 thread (" in info(prefix=("taskset", "-c", "0")).stdout
    chosen = json.loads(info("--json", env={"OPENBLAS_NUM_THREADS": "2"}, prefix=("taskset", "-c", "0")).stdout)
    assert blas_counts(chosen) == {2}


def test_info_text_and_json_say_the_same(tmp_path):
    import json

    facts = json.loads(info("--json", "--out", str(tmp_path)).stdout)
    text = info("--out", str(tmp_path)).stdout
    assert f"natural-control {facts['natural-control']}" in text
    assert f"cpus: {facts['cpus']['usable']} usable, set by {facts['cpus']['set_by']}" in text
    assert "memory: " in text and facts["memory"]["set_by"] in text
    assert f"output folder: {tmp_path}" in text and facts["disk"]["output_folder"] == str(tmp_path)
    assert set(facts["extras"]) == {"cluster", "deep"} and facts["dependencies"]["numpy"]


def test_the_report_machine_line_is_made_of_the_info_facts(tmp_path, monkeypatch):
    from natural_control.infra import info
    from natural_control.infra.info import collect, machine_line
    from natural_control.reporting.report import machine

    budget = memory_budget()  # one reading: free memory moves between the two collections
    monkeypatch.setattr(info, "memory_budget", lambda: budget)
    facts = collect(tmp_path)
    line = machine(tmp_path)
    assert line == machine_line(facts)
    assert f"{facts['cpus']['usable']} usable CPUs" in line and facts["memory"]["set_by"] in line


def test_blas_threads_follow_the_budget_and_the_users_variables_win(monkeypatch):
    monkeypatch.setattr(limits, "cpu_budget", lambda root=None: Limit(3, "the CPU affinity of this process"))
    for name in limits.BLAS_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    assert limits.blas_threads() == {"blas": 3, "openmp": 3}
    assert limits.blas_threads(current={"blas": 1}) == {"blas": 1, "openmp": 3}  # a caller's limit stays
    monkeypatch.setenv("OMP_NUM_THREADS", "5")
    assert limits.blas_threads() == {"blas": 5, "openmp": 5}
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")
    assert limits.blas_threads() == {"blas": 2, "openmp": 5}


def test_info_lists_every_declared_dependency_the_plug_ins_and_where_the_package_is(tmp_path, monkeypatch):
    """The requirements come from the installed metadata, so a dependency added to pyproject.toml
    (filelock, spams-bin) is listed without a second list to keep; pyproject is read here instead."""
    import re
    import tomllib
    from pathlib import Path

    from natural_control.infra.info import collect, format_text

    from .test_plugins import install

    project = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())["project"]
    declared = [re.match(r"[A-Za-z0-9._-]+", line)[0] for line in project["dependencies"]]
    install(tmp_path, "my-codes", "1.2", {"mine": "my_codes:Mine"})
    monkeypatch.syspath_prepend(str(tmp_path))
    facts = collect(tmp_path)
    assert list(facts["dependencies"]) == declared and all(facts["dependencies"].values())
    assert set(facts["extras"]) == set(project["optional-dependencies"]) - {"test", "docs"}
    assert {
        "group": "natural_control.representations",
        "name": "mine",
        "value": "my_codes:Mine",
        "distribution": "my-codes",
        "version": "1.2",
    } in facts["plugins"]
    text = format_text(facts)
    assert "  mine (representations): my_codes:Mine, from my-codes 1.2" in text
    assert Path(facts["location"]) == Path(__import__("natural_control").__file__).parent
    assert f"({facts['location']})" in text.splitlines()[0]
