"""The validation report's LUT model section (templates/lut_model.html.j2)."""

import jinja2

from colorstation.lut.model.sparse import FitReport
from colorstation.validation.documents import fmt


def render(fit: FitReport) -> str:
    env = jinja2.Environment(
        loader=jinja2.PackageLoader("colorstation.validation", "templates"),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
    )
    return env.get_template("lut_model.html.j2").render(report={"lut_model": fit.to_dict()}, fmt=fmt)


def test_fitted_lut_shows_the_residual_and_the_leave_out_estimate():
    fit = FitReport(
        True, (5, 5, 5), 150, (17, 17, 17), 0.0, 0.001, 0.31, 0.92, 0.12, 0.4, 0.55, 124, float("inf"), (2.35, 2.2, 2.5)
    )
    html = render(fit)
    assert "5 × 5 × 5 grid is sparse" in html and "17 × 17 × 17" in html and "150 readings" in html
    assert '<td>Between the readings (leave-out)</td><td class="num">0.12</td>' in html
    assert "0.55" in html and "exponent min" in html and "2.35, 2.2, 2.5" in html


def test_measured_lut_is_one_line():
    html = render(FitReport(False, (12, 12, 12), 1728))
    assert "12 × 12 × 12 grid (1728 readings) is inverted as measured" in html and "<table" not in html
