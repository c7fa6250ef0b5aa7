"""``Accept`` header negotiation."""

from __future__ import annotations

from collections.abc import Sequence

from service.errors import NotAcceptable


def choose_media_type(accept: str | None, offered: Sequence[str]) -> str:
    """The offered type the client prefers most (the first offered for ``*/*`` or none).

    Raises:
        NotAcceptable: nothing offered matches ``accept``.
    """
    if not accept:
        return offered[0]
    ranked: list[tuple[float, int, str]] = []
    for position, part in enumerate(accept.split(",")):
        pieces = [p.strip() for p in part.split(";")]
        media_range, quality = pieces[0].lower(), 1.0
        for parameter in pieces[1:]:
            name, _, value = parameter.partition("=")
            if name.strip() == "q":
                try:
                    quality = float(value)
                except ValueError:
                    quality = 0.0
        if media_range and quality > 0:
            ranked.append((-quality, position, media_range))
    for _, _, media_range in sorted(ranked):
        for media_type in offered:
            kind = media_type.split("/")[0]
            if media_range in (media_type, "*/*", f"{kind}/*"):
                return media_type
    raise NotAcceptable(f"cannot produce {accept!r}; offered: {', '.join(offered)}")
