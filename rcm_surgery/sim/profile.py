"""Realism profiles (config/profiles/*.yaml): how the simulated plant and sensors differ from the model."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rcm_surgery.config import load_yaml
from rcm_surgery.core.validation import finite_array, non_negative_array


@dataclass(frozen=True)
class RealismProfile:
    name: str
    mass_scale: np.ndarray
    coulomb_friction: np.ndarray  # N m
    viscous_friction: np.ndarray  # N m s/rad
    torque_noise_std: np.ndarray  # N m
    external_torque_bias: np.ndarray  # N m
    position_noise_std: float  # rad
    seed: int


def load_profile(name: str) -> RealismProfile:
    """A profile by name ("ideal", "realistic") or path to a YAML file."""
    path = name if name.endswith(".yaml") else f"profiles/{name}.yaml"
    data = load_yaml(path)
    plant, sensing = data["plant"], data["sensing"]
    scale = finite_array(plant["mass_scale"], "mass_scale", (7,))
    if np.any(scale <= 0.0):
        raise ValueError(f"mass_scale must be positive, got {scale}")
    return RealismProfile(
        name=str(data["name"]),
        mass_scale=scale,
        coulomb_friction=non_negative_array(plant["joint_coulomb_friction"], "joint_coulomb_friction", 7),
        viscous_friction=non_negative_array(plant["joint_viscous_friction"], "joint_viscous_friction", 7),
        torque_noise_std=non_negative_array(sensing["torque_noise_std"], "torque_noise_std", 7),
        external_torque_bias=finite_array(sensing["external_torque_bias"], "external_torque_bias", (7,)),
        position_noise_std=float(sensing["position_noise_std"]),
        seed=int(sensing["seed"]),
    )
