"""Shared fixtures: built robots and nominal models are cached per session."""

from __future__ import annotations

import functools

import pytest

from ilckit.model import NominalModel
from ilckit.robots import Robot, get_robot


@functools.cache
def robot(name: str) -> Robot:
    return get_robot(name)


@pytest.fixture(scope="session")
def panda() -> Robot:
    return robot("panda")


@pytest.fixture(scope="session")
def ra605() -> Robot:
    return robot("ra605")


@pytest.fixture()
def panda_model(panda: Robot) -> NominalModel:
    return NominalModel(panda)


@pytest.fixture()
def ra605_model(ra605: Robot) -> NominalModel:
    return NominalModel(ra605)
