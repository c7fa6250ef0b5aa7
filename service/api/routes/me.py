"""``/api/v1/me``: who the token is (the dashboard's sign-in checks a token here)."""

from __future__ import annotations

from fastapi import APIRouter

from service.api.constants import API_PREFIX
from service.api.deps import PrincipalDep
from service.schemas.auth import Me

router = APIRouter(prefix=f"{API_PREFIX}/me", tags=["tokens"])


@router.get("", response_model=Me)
async def get_me(principal: PrincipalDep) -> Me:
    """The token's name and role; 401 without a known token."""
    return Me(name=principal.name, role=principal.role)
