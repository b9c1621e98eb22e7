"""The AirSim ``settings.json`` a recording expects: ComputerVision mode, one
vehicle with a ground camera and an aerial camera and their image sizes."""

from __future__ import annotations

SCENE = 0  # ImageType.Scene


def airsim_settings(cfg, aerial_height: int | None = None) -> dict:
    """settings.json for the ``record`` section ``cfg`` (aerial images square,
    ``aerial_px`` wide, unless ``aerial_height`` says otherwise)."""

    def camera(width: int, height: int, fov: float, pitch: float) -> dict:
        capture = {"ImageType": SCENE, "Width": width, "Height": height}
        capture["FOV_Degrees"] = fov
        pose = {"X": 0.0, "Y": 0.0, "Z": 0.0, "Pitch": pitch, "Roll": 0.0, "Yaw": 0.0}
        return {"CaptureSettings": [capture], **pose}

    return {
        "SeeDocsAt": "https://microsoft.github.io/AirSim/settings/",
        "SettingsVersion": 1.2,
        "SimMode": "ComputerVision",
        "ApiServerPort": cfg.port,
        "ViewMode": "NoDisplay",
        "Vehicles": {
            cfg.vehicle: {
                "VehicleType": "ComputerVision",
                "Cameras": {
                    cfg.ground_camera: camera(
                        cfg.ground_width, cfg.ground_height_px, cfg.fov, 0.0
                    ),
                    cfg.aerial_camera: camera(
                        cfg.aerial_px,
                        aerial_height or cfg.aerial_px,
                        cfg.aerial_fov,
                        cfg.pitch,
                    ),
                },
            }
        },
    }


def camera_captures(settings: dict) -> dict[tuple[str, str], dict]:
    """``(vehicle, camera) → {width, height, fov, pitch}`` of the Scene capture
    of every camera in ``settings`` (what a server renders by default)."""
    out = {}
    for vehicle, spec in settings.get("Vehicles", {}).items():
        for name, cam in spec.get("Cameras", {}).items():
            for cap in cam.get("CaptureSettings", []):
                if cap.get("ImageType", SCENE) == SCENE:
                    out[(vehicle, name)] = {
                        "width": int(cap.get("Width", 256)),
                        "height": int(cap.get("Height", 144)),
                        "fov": float(cap.get("FOV_Degrees", 90.0)),
                        "pitch": float(cam.get("Pitch", 0.0)),
                    }
    return out
