"""`cpsnav guide IMAGE`: run the paper's guidance on one depth image and print its decision."""

from __future__ import annotations

import json
import sys

__all__ = ["register"]


def register(sub) -> None:
    p = sub.add_parser("guide", help="guidance (paper Sec. III) on one 16-bit depth image; prints JSON")
    p.add_argument("image", metavar="IMAGE", help="16-bit PNG/PGM depth image (0 = no data)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--scale", type=float, metavar="MM_PER_UNIT", help="millimetres per pixel unit (default 1)")
    g.add_argument("--tum", action="store_true", help="TUM RGB-D units (5000 per metre)")
    p.add_argument("--ground", metavar="FILE", help="ground model from `cpsnav calibrate-ground`")
    p.add_argument("--mode", choices=["paper", "robust"], help="guidance mode (default: from --config, else paper)")
    p.add_argument("--config", metavar="YAML", help="guidance parameters (e.g. config/guidance.yaml)")
    p.add_argument("--debug", metavar="PNG", help="write the segmentation and ROI overlaid on the depth")
    p.set_defaults(func=run)


def run(args) -> int:
    from cpsnav.cli._depthio import read_image_frame, unit_scale
    from cpsnav.guidance import GroundModel, Guidance, debug_image
    from cpsnav.params import GuidanceParams, load_yaml

    if args.debug:
        from cpsnav.cli._paths import check_output_file

        check_output_file(args.debug, "--debug", (".png",))
    params = load_yaml(args.config, GuidanceParams) if args.config else GuidanceParams()
    if args.mode:
        params = params.with_(mode=args.mode)
    frame = read_image_frame(args.image, unit_scale(args))
    ground = GroundModel.load(args.ground) if args.ground else None
    guid = Guidance(params, ground=ground)
    out = guid.step(frame)
    if args.debug:
        import cv2

        img = debug_image(frame, out, params, ground)
        try:
            ok = cv2.imwrite(args.debug, img)
        except cv2.error:
            ok = False
        if not ok:
            raise OSError(f"{args.debug}: cannot write the debug image (use a .png path in an existing directory)")
    d = out.to_dict()
    result = {
        "xc_n": d["xc_n"], "facing": d["facing"], "omega_d": d["omega_d_radps"], "v_d": d["v_d_mps"],
        "center_depth_m": d["center_depth_m"], "obstacle_fraction": d["obstacle_fraction"], "mode": d["mode"],
        "regime": d["regime"], "xc_px": d["xc_px"], "valid_fraction": d["valid_fraction"],
        "passage_width_m": d["passage_width_m"], "min_obstacle_depth_m": d["min_obstacle_depth_m"],
        "stopped": d["stopped"], "ground": bool(ground),
    }
    json.dump(result, sys.stdout, allow_nan=False)
    sys.stdout.write("\n")
    return 0
