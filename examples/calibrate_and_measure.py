#!/usr/bin/env python3
"""The whole job: render circle-grid views, calibrate (compare methods), measure gear frames, print
and plot.  Run: PYTHONPATH=build/python /usr/bin/python3 examples/calibrate_and_measure.py [OUT_DIR]"""
import sys

import numpy as np

import circlemetry as cm

truth_cam = cm.preset_camera("paper_mild_quarter")  # the paper's camera at 1/4 scale
board = cm.BoardSpec(rows=9, cols=12, spacing_mm=10.0, diameter_mm=5.0)
images = [cm.render_board_view(truth_cam, board, pose, noise_dn=1.0, seed=1, view_index=i)[0]
          for i, pose in enumerate(cm.sample_board_poses(truth_cam, board, 16, seed=1))]

calib = cm.calibrate(images, board, method="iterate", compare=["zhang", "exact"])
print(calib.summary())
print(f"{'truth':32} {truth_cam.fx:12.3f} {truth_cam.fy:12.3f} {truth_cam.cx:10.3f} {truth_cam.cy:10.3f}")
print("fx, cx σ:", np.round(calib.uncertainty.intrinsics_stddev[[0, 2]], 3))

gear = cm.GearSpec(addendum_diameter_mm=120.0, teeth=40)  # teeth big enough at 1/4 scale
for i, pose in enumerate(cm.sample_gear_poses(truth_cam, gear, 4, seed=2, distance_mm=500, tilt_deg=8)):
    frame, truth = cm.render_gear_frame(truth_cam, gear, pose, noise_dn=1.0, seed=2, frame_index=i)
    r = cm.measure_gear(frame, calib.camera, gear, frame=f"frame{i}")
    error = np.linalg.norm(r.center_mm - truth.center_mm) if r.ok else float("nan")
    print(f"{r.frame}: ok={r.ok} centre {r.center_mm.round(3).tolist()} mm, error {error:.3f} mm, "
          f"{r.corners_used} corners {r.error or ''}")

if len(sys.argv) > 1:  # plot the residuals and the last frame with its corners
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 5))
    for name, result in calib.comparison.items():
        res = np.vstack([v.residual_px for v in result.views if v.used])
        ax1.scatter(res[:, 0], res[:, 1], s=2, label=f"{name} rms {result.rms_px:.4f} px")
    ax1.set(title="calibration residuals (px)", aspect="equal"), ax1.legend()
    ax2.imshow(frame, cmap="gray"), ax2.set_title(r.frame)
    ax2.plot(*r.measurement.used_corners_px.T, "r.", ms=1)
    fig.savefig(f"{sys.argv[1]}/calibrate_and_measure.png", dpi=100)
