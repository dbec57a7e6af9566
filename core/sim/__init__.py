"""The MuJoCo CMU humanoid performing p2v motions: retargeting, physics preview, rendering."""

from core.sim.compare import PositionError as PositionError
from core.sim.compare import compare_poses as compare_poses
from core.sim.compare import compare_to_skeleton as compare_to_skeleton
from core.sim.compare import refit_skeleton as refit_skeleton
from core.sim.errors import RenderError as RenderError
from core.sim.errors import RetargetError as RetargetError
from core.sim.errors import SimError as SimError
from core.sim.humanoid import HUMANOID_XML as HUMANOID_XML
from core.sim.humanoid import R_MJ_ASF as R_MJ_ASF
from core.sim.humanoid import body_positions as body_positions
from core.sim.humanoid import load_humanoid as load_humanoid
from core.sim.humanoid import load_spec as load_spec
from core.sim.ik import JointMatch as JointMatch
from core.sim.ik import match_joints as match_joints
from core.sim.ik import retarget_ik as retarget_ik
from core.sim.joint_map import JointMap as JointMap
from core.sim.joint_map import joint_map as joint_map
from core.sim.joint_map import robot_model as robot_model
from core.sim.joint_map import to_qpos as to_qpos
from core.sim.physics import Tracking as Tracking
from core.sim.physics import track as track
from core.sim.render import render_frames as render_frames
from core.sim.render import render_gif as render_gif
from core.sim.render import render_mp4 as render_mp4
from core.sim.render import render_strip as render_strip
from core.sim.render import tracking_camera as tracking_camera
from core.sim.retarget import Retargeted as Retargeted
from core.sim.retarget import is_cmu_motion as is_cmu_motion
from core.sim.retarget import retarget as retarget
from core.sim.retarget import retarget_direct as retarget_direct

__all__ = ["PositionError", "compare_poses", "compare_to_skeleton", "refit_skeleton",
           "RenderError", "RetargetError", "SimError", "HUMANOID_XML", "R_MJ_ASF",
           "body_positions", "load_humanoid", "load_spec", "JointMatch", "match_joints",
           "retarget_ik", "Tracking", "track", "render_frames", "render_gif", "render_mp4",
           "render_strip", "tracking_camera", "Retargeted", "retarget_direct", "retarget",
           "is_cmu_motion", "JointMap", "joint_map", "robot_model", "to_qpos"]
