"""metrics.json's notes (freqsep/application/notes.py): a sentence per region whose
identification was poor and per region whose cross-correlation model was not significant."""

import json

from freqsep.application.notes import strict_metrics


def _metrics(regions):
    return {"supervisor": {"regions": regions}, "notes": []}


def test_a_model_that_is_not_significant_is_named_with_its_ratio_and_the_remedy():
    regions = [
        {
            "model_error_online": 0.2,
            "poorly_identified": False,
            "model_noise_ratio": 0.1,
            "model_significant": True,
        },
        {
            "model_error_online": 1.52,
            "poorly_identified": True,
            "model_noise_ratio": 7.63,
            "model_significant": False,
        },
        {
            "model_error_online": None,
            "poorly_identified": None,
            "model_noise_ratio": None,
            "model_significant": None,
        },
    ]
    notes = strict_metrics(_metrics(regions))["notes"]
    assert [n for n in notes if n.startswith("Region 1 was poorly identified")]
    (line,) = [n for n in notes if "was not significant" in n]
    assert line.startswith("Region 1's cross-correlation model G_1")
    assert "7.63" in line and "joint phase" in line and "regions.excitation" in line
    assert not [n for n in notes if n.startswith(("Region 0", "Region 2"))]
    json.dumps(strict_metrics(_metrics(regions)), allow_nan=False)
