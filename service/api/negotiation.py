"""``Accept`` header negotiation (RFC 9110 §12.5.1)."""

from __future__ import annotations

from collections.abc import Sequence

from service.errors import NotAcceptable


def _ranges(accept: str) -> list[tuple[str, float]]:
    ranges = []
    for part in accept.split(","):
        pieces = [p.strip() for p in part.split(";")]
        media_range, quality = pieces[0].lower(), 1.0
        if not media_range:
            continue
        for parameter in pieces[1:]:
            name, _, value = parameter.partition("=")
            if name.strip().lower() == "q":
                try:
                    quality = min(max(float(value), 0.0), 1.0)
                except ValueError:
                    quality = 0.0
        ranges.append((media_range, quality))
    return ranges


def _quality(media_type: str, ranges: list[tuple[str, float]]) -> tuple[float, int]:
    """The q of the most specific range matching ``media_type``, and its header position.

    No matching range means q = 0.
    """
    kind = media_type.split("/")[0]
    best_specificity, quality, position = 0, 0.0, len(ranges)
    for index, (media_range, q) in enumerate(ranges):
        specificity = {media_type: 3, f"{kind}/*": 2, "*/*": 1}.get(media_range, 0)
        if specificity > best_specificity:
            best_specificity, quality, position = specificity, q, index
    return quality, position


def choose_media_type(accept: str | None, offered: Sequence[str]) -> str:
    """The offered type with the highest quality.

    Ties go to the range the client listed first, then to the earlier offer.

    Each offered type takes the quality of the most specific range that matches it, so
    ``application/json;q=0, */*`` refuses JSON but accepts the rest, and
    ``application/json;q=0.9, */*;q=0.95`` prefers anything to JSON.

    Raises:
        NotAcceptable: no offered type has a quality above zero.
    """
    if not accept or not accept.strip():
        return offered[0]
    ranges = _ranges(accept)
    scored = []
    for offer_index, media_type in enumerate(offered):
        quality, position = _quality(media_type, ranges)
        scored.append((quality, -position, -offer_index, media_type))
    quality, _, _, media_type = max(scored)
    if quality <= 0:
        raise NotAcceptable(f"cannot produce {accept!r}; offered: {', '.join(offered)}")
    return media_type
