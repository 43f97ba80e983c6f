"""Effects at matched error: trace's sample rays, the fewest whose error against a many-ray trace is at most
march's, then both timed."""
import pytest

from compare.bench.effects import matching as effect_matching


@pytest.mark.parametrize("effect", ["soft-shadows", "ao"])
def test_the_match_is_the_first_count_no_worse_than_march(gl_context, effect):
    record = effect_matching.match(effect, n=2, size=(32, 32), counts=(1, 2, 4, 8), reference_rays=64, repeats=1,
                                   progress=lambda line: None)
    tried = record["tried"]
    assert [t["rays"] for t in tried] == [1, 2, 4, 8][:len(tried)]
    assert all(t["mean_abs_error"] > record["march_error"] for t in tried[:-1])  # every earlier count was worse
    if record["matched_rays"] is None:
        assert len(tried) == 4 and tried[-1]["mean_abs_error"] > record["march_error"]
        assert "never matched" in effect_matching.sentence(record)
    else:
        assert record["matched_rays"] == tried[-1]["rays"] and tried[-1]["mean_abs_error"] <= record["march_error"]
        assert record["trace_s"]["median"] > 0 and record["march_s"]["median"] > 0
        assert f"{record['parameter']} = {record['matched_rays']}" in effect_matching.sentence(record)


def test_a_count_that_never_matches_is_said_and_an_unknown_effect_refused():
    record = {"effect": "ao", "n": 2, "size": [32, 32], "parameter": "ao_rays", "reference_rays": 64,
              "judged": "every pixel both see alike", "march_error": 0.01, "matched_rays": None, "repeats": 1,
              "tried": [{"rays": 1, "mean_abs_error": 0.2}, {"rays": 2, "mean_abs_error": 0.1}]}
    assert effect_matching.sentence(record).endswith("trace never matched it up to ao_rays = 2 (error 0.1)")
    with pytest.raises(ValueError, match="use one of soft-shadows, ao"):
        effect_matching.match("glow")
