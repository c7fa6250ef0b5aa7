"""``service.api.negotiation.choose_media_type``: ``Accept`` against what a route offers."""

from __future__ import annotations

import pytest

from service.api.negotiation import choose_media_type
from service.errors import NotAcceptable

OFFERED = ("application/json", "text/csv", "image/png")


@pytest.mark.parametrize("accept", [None, "", "*/*", "*/*;q=0.8"])
def test_no_preference_gets_the_first_offered(accept: str | None) -> None:
    assert choose_media_type(accept, OFFERED) == "application/json"


@pytest.mark.parametrize(
    ("accept", "chosen"),
    [
        ("text/csv", "text/csv"),
        ("image/png", "image/png"),
        ("application/json", "application/json"),
        ("image/*", "image/png"),
        ("text/*", "text/csv"),
        ("TEXT/CSV", "text/csv"),
        (" text/csv ; charset=utf-8", "text/csv"),
        ("text/html, text/csv", "text/csv"),
        ("text/html, image/png;q=0.1", "image/png"),
    ],
)
def test_an_exact_or_wildcard_match_is_chosen(accept: str, chosen: str) -> None:
    assert choose_media_type(accept, OFFERED) == chosen


@pytest.mark.parametrize(
    ("accept", "chosen"),
    [
        ("text/csv;q=0.5, image/png", "image/png"),
        ("image/png;q=0.2, text/csv;q=0.9, application/json;q=0.5", "text/csv"),
        ("*/*;q=0.1, image/png", "image/png"),
        # RFC 9110: */* at 0.95 rates every other type above JSON's explicit 0.9
        ("application/json;q=0.9, */*;q=0.95", "text/csv"),
        ("text/csv;q=1.0, image/png;q=1", "text/csv"),  # equal quality: header order
        ("image/png, text/csv", "image/png"),
    ],
)
def test_quality_values_rank_the_ranges(accept: str, chosen: str) -> None:
    assert choose_media_type(accept, OFFERED) == chosen


@pytest.mark.parametrize(
    "accept",
    [
        "text/html",
        "application/xml, text/html;q=0.9",
        "image/png;q=0",
        "text/csv;q=0, image/png;q=0.0",
        "audio/*",
    ],
)
def test_nothing_acceptable_raises_406(accept: str) -> None:
    with pytest.raises(NotAcceptable) as raised:
        choose_media_type(accept, OFFERED)
    assert raised.value.status == 406
    assert "text/csv" in raised.value.detail


def test_a_zero_quality_type_is_refused_even_under_a_wildcard() -> None:
    # RFC 9110 12.5.1: the more specific range wins, and q=0 means "not acceptable"
    assert choose_media_type("application/json;q=0, */*", OFFERED) == "text/csv"


def test_the_offer_order_breaks_wildcard_ties() -> None:
    assert choose_media_type("*/*", ("image/png", "text/csv")) == "image/png"
    assert choose_media_type("text/*", ("text/plain", "text/csv")) == "text/plain"
