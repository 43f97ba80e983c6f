"""compare.bench.targets.march_speed_probe: the march variants against the plain GLSL peer, measured back to back."""
import subprocess
import sys

import pytest

from compare.bench.targets import march_speed_probe as probe

pytestmark = pytest.mark.gl


def test_every_variant_is_timed_in_cpu_and_wall_and_judged_against_exact():
    result = probe.measure(2, (24, 24), {"ours": {}, "sphere": {"bound": "sphere"}}, repeats=1)
    assert list(result) == ["peer", "ours", "sphere"]
    for row in result.values():
        # The CPU clock found the renderers' timers: every span was timed in CPU seconds too.
        assert row["render_s_median"] > 0 and row["cpu_s_median"] > 0
        assert 0 <= row["mismatch_%"] <= 100 and isinstance(row["check_passed"], bool)
    assert result["peer"]["speed_vs_peer"] == 1.0


def test_a_malformed_variant_is_one_line_exit_2():
    done = subprocess.run([sys.executable, "-m", "compare.bench.targets.march_speed_probe", "--variant", "x={bad"],
                          capture_output=True, text=True)
    assert done.returncode == 2 and "write name=JSON settings" in done.stderr.strip().splitlines()[-1]
