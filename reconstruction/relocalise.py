"""Finding the camera again after tracking is lost (relocalisation), against the model built so far.

When frame-to-model and frame-to-frame tracking both fail (a gap in the frames,
a fast turn, a stretch of bad depth), candidates are tried in this order, each
starting from the last frame whose pose was accepted (the *anchor*):

1. constant velocity: the anchor's pose moved on by the last velocity for the
   time since the anchor, so a gap of dropped frames is bridged;
2. a wider frame-to-model search: the model rendered at the anchor's pose, the
   frame aligned to it with a coarser pyramid (four levels) and a correspondence
   distance of 20 cm, starting from (1) and from the anchor's pose;
3. global registration: FPFH features and RANSAC between the frame's points and
   the model's surface within reach of the anchor's camera, refined by
   point-to-plane ICP (Open3D); up to twelve RANSAC runs (many find nothing),
   until one fits well; of the fits within 0.05 of the best ICP fitness the one
   nearest the anchor wins (a scene of boxes and planes has symmetric false matches).

A candidate is only a starting point. The tracker's ``verify`` tracks the frame
frame-to-model from it with the normal settings, twice (the second time from the
first result), and the pose is accepted only when the fitness, inlier RMSE and
coverage checks pass each time, the refinement stays near the candidate, and the
inliers make up at least 80 % of the pixels that overlap the model (a wrong pose
that happens to lie on the model's planes overlaps much but agrees little). The
tracker keeps integration paused until the relocalised camera is confirmed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from labeling.projection import back_project
from labeling.run import Intrinsics
from reconstruction.odometry import OdometryConfig, register
from reconstruction.tracker_config import TrackerConfig

WIDE_ITERATIONS = (20, 10, 10, 5)  # four pyramid levels, coarse to fine
WIDE_DEPTH_DIFF = 0.2  # metres
FEATURE_VOXEL = 0.04  # metres: the point spacing for FPFH and RANSAC (at least 2.5 voxels)
FRAME_POINTS, MODEL_POINTS = 2500, 10000  # at most this many points get features (they cost the most time)
RANSAC_ITERATIONS, RANSAC_CONFIDENCE = 10000, 0.999
MIN_GLOBAL_FITNESS = 0.3  # share of the frame's points near the model after ICP
GOOD_GLOBAL_FITNESS, GLOBAL_TRIES = 0.9, 12  # RANSAC runs again (another seed) until ICP reaches this fitness
FITNESS_TIE = 0.05  # fits within this much ICP fitness of the best count as equally good
MIN_AGREEMENT = 0.8  # inlier share / share of the frame's pixels the model covers
MIN_POINTS = 30  # fewer downsampled points than this on either side: no global registration


def scale_motion(motion: np.ndarray, factor: float) -> np.ndarray:
    """The rigid ``motion`` (4×4) scaled by ``factor``: rotation angle and translation times ``factor``."""
    import cv2

    rotation, _ = cv2.Rodrigues(motion[:3, :3])
    out = np.eye(4)
    out[:3, :3] = cv2.Rodrigues(rotation * factor)[0]
    out[:3, 3] = motion[:3, 3] * factor
    return out


@dataclass
class Anchor:
    """The last accepted frame: its pose and depth timestamp, and the motion per ``frame_dt`` seconds before it."""

    pose: np.ndarray
    timestamp: float
    velocity: np.ndarray
    frame_dt: float

    def predict(self, timestamp: float) -> np.ndarray:
        """Constant-velocity pose at ``timestamp``."""
        steps = (timestamp - self.timestamp) / self.frame_dt if self.frame_dt > 0 else 1.0
        return self.pose @ scale_motion(self.velocity, max(steps, 0.0))


# candidate pose -> (refined pose, fitness, coverage) when the tracker's checks accept it, else None
Verify = Callable[[np.ndarray], "tuple[np.ndarray, float, float] | None"]


class Relocaliser:
    """Searches for a lost camera in ``model`` (an ``open3d.t.pipelines.slam.Model``); see the module doc."""

    def __init__(self, config: TrackerConfig, intrinsics: Intrinsics, depth_scale: float, model):
        self.config, self.intrinsics, self.scale, self.model = config, intrinsics, depth_scale, model
        self.wide = OdometryConfig("p2p", WIDE_ITERATIONS, config.depth_max, WIDE_DEPTH_DIFF,
                                   config.mask_dilation, config.undistort, config.device)
        self.feature_voxel = max(FEATURE_VOXEL, 2.5 * config.voxel_size)
        # (anchor pose, model points near it, their features): the model only grows at an accepted frame,
        # which moves the anchor, so the anchor's pose tells whether the model changed.
        self._surface = None

    def search(self, anchor: Anchor, timestamp: float, rgbd, depth: np.ndarray, valid: int,
               raycast: Callable[[np.ndarray], dict], verify: Verify) -> tuple[np.ndarray, str] | None:
        """(pose, how it was found) or None, trying the candidates in order.

        ``rgbd`` is the frame on the device, ``depth`` its masked uint16 depth with ``valid`` usable pixels,
        ``raycast(pose)`` renders the model (the tracker's raycast), ``verify`` checks a candidate.
        """
        predicted = anchor.predict(timestamp)
        pose = self._confirm(predicted, verify)
        if pose is not None:
            return pose, "constant velocity"
        target = raycast(anchor.pose)["target"]
        for start in (np.linalg.inv(anchor.pose) @ predicted, np.eye(4)):
            estimate = register(rgbd, target, self.intrinsics, self.scale, valid, self.wide, start)
            pose = self._confirm(anchor.pose @ estimate.transform, verify) if estimate.ok else None
            if pose is not None:
                return pose, "wide frame-to-model"
        candidate = self.register_globally(anchor.pose, depth)
        pose = self._confirm(candidate, verify) if candidate is not None else None
        return (pose, "global registration") if pose is not None else None

    @staticmethod
    def _confirm(candidate: np.ndarray, verify: Verify) -> np.ndarray | None:
        """The pose refined twice from ``candidate`` when every check passes (module doc), else None."""
        first = verify(candidate)
        second = verify(first[0]) if first is not None else None
        if second is None or second[1] < MIN_AGREEMENT * second[2]:
            return None
        return second[0]

    # ----- global registration ----------------------------------------------

    def _features(self, points, limit: int):
        """Downsampled legacy point cloud (at most about ``limit`` points) with normals, and its FPFH features
        (None when it has fewer than MIN_POINTS points)."""
        import open3d as o3d

        reg = o3d.pipelines.registration
        cloud = points.voxel_down_sample(self.feature_voxel)
        if len(cloud.points) < MIN_POINTS:
            return cloud, None
        if len(cloud.points) > limit:
            cloud = cloud.uniform_down_sample(-(-len(cloud.points) // limit))
        cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2 * self.feature_voxel, max_nn=30))
        features = reg.compute_fpfh_feature(cloud, o3d.geometry.KDTreeSearchParamHybrid(
            radius=5 * self.feature_voxel, max_nn=100))
        return cloud, features

    def _model_surface(self, anchor_pose: np.ndarray):
        """The model's surface points within reach of the anchor's camera (the frame can only see those)."""
        import open3d as o3d

        if self._surface is not None and np.array_equal(self._surface[0], anchor_pose):
            return self._surface[1:]
        points = self.model.voxel_grid.extract_point_cloud(self.config.raycast_min_weight).cpu().to_legacy()
        xyz = np.asarray(points.points)
        near = np.linalg.norm(xyz - anchor_pose[:3, 3], axis=1) <= self.config.depth_max + 0.5
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz[near]))
        self._surface = (anchor_pose, *self._features(cloud, MODEL_POINTS))
        return self._surface[1:]

    def register_globally(self, anchor_pose: np.ndarray, depth: np.ndarray) -> np.ndarray | None:
        """World-from-camera from FPFH + RANSAC + ICP, or None when the frame or the model has too little surface."""
        import open3d as o3d

        reg = o3d.pipelines.registration
        v, u = np.nonzero((depth > 0) & (depth < self.config.depth_max * self.scale))
        if len(u) < 100:
            return None
        camera = back_project(u, v, depth[v, u] / self.scale, self.intrinsics)
        source, source_features = self._features(o3d.geometry.PointCloud(o3d.utility.Vector3dVector(camera)),
                                                 FRAME_POINTS)
        target, target_features = self._model_surface(anchor_pose)
        if source_features is None or target_features is None:
            return None
        distance = 1.5 * self.feature_voxel
        found = []
        for seed in range(GLOBAL_TRIES):
            o3d.utility.random.seed(seed)
            coarse = reg.registration_ransac_based_on_feature_matching(
                source, target, source_features, target_features, True, distance,
                reg.TransformationEstimationPointToPoint(False), 3,
                [reg.CorrespondenceCheckerBasedOnEdgeLength(0.9), reg.CorrespondenceCheckerBasedOnDistance(distance)],
                reg.RANSACConvergenceCriteria(RANSAC_ITERATIONS, RANSAC_CONFIDENCE))
            if coarse.fitness < MIN_GLOBAL_FITNESS:
                continue
            fine = reg.registration_icp(source, target, self.feature_voxel, coarse.transformation,
                                        reg.TransformationEstimationPointToPlane())
            if fine.fitness >= MIN_GLOBAL_FITNESS:
                found.append((fine.fitness, np.asarray(fine.transformation)))
            if fine.fitness >= GOOD_GLOBAL_FITNESS:
                break
        if not found:
            return None
        # a symmetric scene fits a wrong pose as well as the right one: of the best fits, the nearest the anchor
        top = max(fitness for fitness, _ in found)
        near = [pose for fitness, pose in found if fitness >= top - FITNESS_TIE]
        return min(near, key=lambda pose: np.linalg.norm(pose[:3, 3] - anchor_pose[:3, 3]))
