"""Regenerate the README's figures: `python docs/make_figures.py` (writes into docs/)."""

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mediapy  # noqa: E402
import mujoco  # noqa: E402

from hybridsusp_mj.atomic_files import atomic_path, save_figure  # noqa: E402
from hybridsusp_mj.kinematics import corner_kinematics  # noqa: E402
from hybridsusp_mj.plots import plot_iso_road_psd, plot_kinematics  # noqa: E402
from hybridsusp_mj.render import VideoSettings, prepare_model  # noqa: E402
from hybridsusp_mj.resources import scene_path  # noqa: E402
from hybridsusp_mj.rig import build_rig  # noqa: E402
from hybridsusp_mj.roads import IsoRoad  # noqa: E402

DOCS = Path(__file__).parent


def main() -> None:
    rig = build_rig(xml=scene_path("showroom"))
    data = rig.make_data()
    prepare_model(rig.model, VideoSettings(width=480, height=360, quality="high"))  # anti-aliased stills
    with mujoco.Renderer(rig.model, 360, 480) as renderer:
        for camera in ("corner", "wide"):
            renderer.update_scene(data, camera=camera)
            with atomic_path(DOCS / f"{camera}.png") as temporary:
                mediapy.write_image(temporary, renderer.render())
    plot_kinematics(corner_kinematics(build_rig()), DOCS / "kinematics.png")
    ax = plot_iso_road_psd(IsoRoad("C", speed=20.0, seed=1, duration=200.0))
    ax.set_ylim(1e-8, 1e-2)
    ax.set_xlim(5e-3, 5.0)
    save_figure(ax.figure, DOCS / "iso_road_psd.png", dpi=90, bbox_inches="tight")


if __name__ == "__main__":
    main()
