"""Pydantic models at the REST boundary: what the API returns."""

from __future__ import annotations

from datetime import datetime
from typing import Literal
from uuid import UUID

from pydantic import BaseModel, ConfigDict, Field


class ErrorOut(BaseModel):
    """Every error response: one readable line."""

    detail: str


class HealthOut(BaseModel):
    """The server is up and its database answers."""

    status: Literal["ok"] = "ok"
    database: Literal["ok"] = "ok"


class DeviceSummary(BaseModel):
    """What the compiled device contains (as ``python -m sim.devices`` reports it)."""

    model_config = ConfigDict(frozen=True)

    bodies: int = Field(description="Bodies, the world body not counted.")
    geoms: int = Field(description="Geoms, planes included.")
    sites: list[str] = Field(description="Names of the named sites, in model order.")
    joints: int = Field(description="Joints of any type.")
    meshes: int = Field(description="Mesh assets.")
    bbox_min_m: tuple[float, float, float] = Field(description="Lower corner of the box around all non-plane geoms.")
    bbox_max_m: tuple[float, float, float] = Field(description="Upper corner of that box.")


class DeviceOut(BaseModel):
    """An uploaded device."""

    model_config = ConfigDict(from_attributes=True)

    id: UUID
    name: str
    filename: str = Field(description="The uploaded file's name, for display only.")
    size_bytes: int
    summary: DeviceSummary
    created_at: datetime
