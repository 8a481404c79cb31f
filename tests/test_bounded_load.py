"""No model file can exhaust memory or load poisoned content (``agents.safe_io``, ``agents.policy``).

Each bad zip (a member that inflates to 2.5 GiB, JSON nested 100,000 deep, a NaN weight, a
negative variance, weights of another shape than the declared ``net_arch``, a ``net_arch`` of
1e18) is refused in one line naming the file, by ``load_policy`` and by every CLI path that
loads a model (``--model``, ``--init-from``, ``--from-model``, ``--policy``). The peak memory of
a load of the zip bomb, measured in a fresh process, stays under 1 GB.
"""

from __future__ import annotations

import io
import json
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from test_safe_load import COMMANDS, PRETRAINED, SOURCES, SWEEP_JSON

from agents.cli import main
from agents.policy import NORMALISATION_MEMBER, load_policy
from agents.safe_io import MAX_JSON_DEPTH, MAX_MEMBER_BYTES, json_depth, loads_json

BOMB_BYTES = 5 * 2**29  # 2.5 GiB of zeros, deflated to about 11 MB
ROOT = Path(__file__).resolve().parent.parent


class Bombs(dict[str, Path]):
    """Member name -> a zip holding only that member, inflating to ``BOMB_BYTES``, made when first asked for."""

    def __init__(self, folder: Path) -> None:
        super().__init__()
        self.folder = folder

    def __missing__(self, name: str) -> Path:
        path = self.folder / f"{name}.zip"
        chunk = bytes(2**26)
        with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as archive:
            with archive.open(name, "w", force_zip64=True) as member:
                for _ in range(BOMB_BYTES // len(chunk)):
                    member.write(chunk)
        self[name] = path
        return path


@pytest.fixture(scope="module")
def bombs(tmp_path_factory: pytest.TempPathFactory) -> Bombs:
    return Bombs(tmp_path_factory.mktemp("bombs"))


def contents_of(source: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(source) as archive:
        return {name: archive.read(name) for name in archive.namelist()}


def write_zip(target: Path, contents: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(target, "w") as archive:
        for name, raw in contents.items():
            archive.writestr(name, raw)
    return target


def poisoned(case: str, source: Path, target: Path, bombs: Bombs) -> Path:
    """``source`` with one poison: ``case`` names it (``bomb:MEMBER`` for the zip bomb in MEMBER)."""
    import torch

    contents = contents_of(source)
    if case.startswith("bomb:"):
        member = case.removeprefix("bomb:")
        shutil.copy(bombs[member], target)  # the bomb's member is kept as deflated, the others appended
        with zipfile.ZipFile(target, "a") as archive:
            for name, raw in contents.items():
                if name != member:
                    archive.writestr(name, raw)
        return target
    data = json.loads(contents["data"])
    record = json.loads(contents[NORMALISATION_MEMBER])
    if case == "deep json":
        contents["data"] = b"[" * 100_000 + b"]" * 100_000
    elif case == "nan weight":
        state = torch.load(io.BytesIO(contents["policy.pth"]), weights_only=True)
        state["action_net.weight"][0, 0] = float("nan")
        buffer = io.BytesIO()
        torch.save(state, buffer)
        contents["policy.pth"] = buffer.getvalue()
    elif case == "negative variance":
        record["var"][0] = -1.0
        contents[NORMALISATION_MEMBER] = json.dumps(record).encode()
    elif case == "wrong shape":
        data["policy_kwargs"]["net_arch"] = {"pi": [32, 32], "vf": [64, 64]}
        contents["data"] = json.dumps(data).encode()
    elif case == "huge net_arch":
        data["policy_kwargs"]["net_arch"] = {"pi": [10**18], "vf": [10**18]}
        contents["data"] = json.dumps(data).encode()
    else:
        raise AssertionError(case)
    return write_zip(target, contents)


MESSAGES = {
    "bomb:policy.pth": f"policy.pth inflates to {BOMB_BYTES} bytes, over the cap of {MAX_MEMBER_BYTES}",
    "bomb:data": f"data inflates to {BOMB_BYTES} bytes, over the cap",
    f"bomb:{NORMALISATION_MEMBER}": f"{NORMALISATION_MEMBER} inflates to {BOMB_BYTES} bytes, over the cap",
    "deep json": f"data: JSON nested 100000 deep, deeper than {MAX_JSON_DEPTH}",
    "nan weight": "policy.pth: action_net.weight holds NaN or infinite values",
    "negative variance": f"{NORMALISATION_MEMBER}: a negative variance",
    "wrong shape": "policy.pth: hidden layers of [64, 64], where the declared net_arch gives the actor [32, 32]",
    "wrong shape (any width)": "where the declared net_arch gives the actor [32, 32]",
    "huge net_arch": "data's policy_kwargs net_arch=",
}


# Each bomb takes seconds to build: the policy's is the fast tier's (the CLI cases build it too), the others the slow's.
@pytest.mark.parametrize(
    "case",
    [
        pytest.param(case, marks=pytest.mark.slow) if case.startswith("bomb:") and case != "bomb:policy.pth" else case
        for case in sorted(set(MESSAGES) - {"wrong shape (any width)"})
    ],
)
def test_load_policy_refuses_each_poison_in_one_line(case: str, tmp_path: Path, bombs: Bombs) -> None:
    evil = poisoned(case, PRETRAINED / "ppo-RisUav-v0.zip", tmp_path / "evil.zip", bombs)
    with pytest.raises(ValueError) as refusal:
        load_policy(evil)
    message = str(refusal.value)
    assert "\n" not in message and message.startswith(f"{evil}: ") and MESSAGES[case] in message, message


CLI_CASES = ("bomb:policy.pth", "deep json", "nan weight", "negative variance", "wrong shape")


@pytest.mark.parametrize("case", CLI_CASES)
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_every_model_path_refuses_each_poison_in_one_line(
    command: str, case: str, tmp_path: Path, bombs: Bombs, capsys: pytest.CaptureFixture[str]
) -> None:
    source = PRETRAINED / SOURCES.get(command, "ppo-RisUav-v0.zip")
    evil = poisoned(case, source, tmp_path / "evil.zip", bombs)
    (tmp_path / "sweep.json").write_text(SWEEP_JSON.read_text())
    argv = [a.format(tmp=tmp_path, zip=evil) for a in COMMANDS[command]]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"ris-uav {COMMANDS[command][0]}: error: "), err
    # The sources' hidden widths differ (the multi-user clone's are 256): the declared [32, 32] is said.
    expected = MESSAGES["wrong shape (any width)" if case == "wrong shape" else case]
    assert str(evil) in err and expected in err, err


def test_a_load_of_the_zip_bomb_stays_under_1_gb(tmp_path: Path, bombs: Bombs) -> None:
    evil = poisoned("bomb:policy.pth", PRETRAINED / "ppo-RisUav-v0.zip", tmp_path / "evil.zip", bombs)
    with zipfile.ZipFile(evil) as archive:
        assert archive.getinfo("policy.pth").file_size == BOMB_BYTES  # the test can fail: 2.5 GiB if read
    # The peak of this process's own memory (VmHWM, KiB): ``ru_maxrss`` would carry over the peak of
    # the process that forked it (Linux keeps it across exec), a whole test session's.
    script = (
        "import sys\n"
        "from agents.policy import load_policy\n"
        "try:\n"
        "    load_policy(sys.argv[1])\n"
        "except ValueError as exc:\n"
        "    print('refused:', exc)\n"
        "status = open('/proc/self/status').read().split('VmHWM:')[1]\n"
        "print(int(status.split()[0]))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script, str(evil)], capture_output=True, text=True, cwd=ROOT, timeout=300, check=True
    )
    lines = done.stdout.strip().splitlines()
    assert lines[0].startswith("refused:")
    assert int(lines[-1]) * 1024 < 1e9, f"peak RSS {int(lines[-1]) / 1024:.0f} MiB"


def test_json_depth_ignores_brackets_in_strings_and_bounds_nesting() -> None:
    assert json_depth(b'{"a": "[[[[{{{", "b": [1, [2]]}') == 3
    assert json_depth(b'"\\"[[["') == 0
    assert loads_json(b"[" * MAX_JSON_DEPTH + b"]" * MAX_JSON_DEPTH, "x") is not None
    with pytest.raises(ValueError, match=f"x: JSON nested {MAX_JSON_DEPTH + 1} deep"):
        loads_json(b"[" * (MAX_JSON_DEPTH + 1) + b"]" * (MAX_JSON_DEPTH + 1), "x")
