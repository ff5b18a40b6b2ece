"""Names in the MJCF (never ids: ids are resolved from a compiled model)."""

import pathlib

REPO_ROOT = pathlib.Path(__file__).resolve().parent.parent
MODEL_DIR = REPO_ROOT / "models" / "quadchair"
ROBOT_XML = MODEL_DIR / "quadchair.xml"
SCENE_STAIRS_XML = MODEL_DIR / "scene_stairs.xml"

LEGS = ("FL", "FR", "RL", "RR")
# Fore/aft and left/right sign of each leg, in LEGS order.
LEG_SIGN_X = (1.0, 1.0, -1.0, -1.0)
LEG_SIGN_Y = (1.0, -1.0, 1.0, -1.0)

# Joints driven while walking (hip ab/ad, hip pitch, knee), leg-major.
WALK_JOINTS = tuple(
    f"{leg}_{j}" for leg in LEGS for j in ("hip", "upper1", "lower")
)
# Thigh-yaw (wheel steering) joints, held at 0 while walking.
STEER_JOINTS = tuple(f"{leg}_upper2" for leg in LEGS)
WHEEL_JOINTS = tuple(f"{leg}_wheel" for leg in LEGS)
CHAIR_JOINTS = (
    "chair_arm",
    "chair_slider",
    "chair_yaw",
    "chair_seat_tilt",
    "chair_back",
    "chair_footrest",
    "chair_armrest_left",
    "chair_armrest_right",
)

ROOT_BODY = "trunk"
ROOT_JOINT = "root"
PASSENGER_BODY = "passenger"
SEAT_BODY = "chair_seat"
TOE_GEOMS = tuple(f"{leg}_toe" for leg in LEGS)
TOE_SITES = tuple(f"{leg}_toe" for leg in LEGS)
WHEEL_GEOMS = tuple(f"{leg}_wheel" for leg in LEGS)
SHANK_GEOMS = tuple(f"{leg}_shank" for leg in LEGS)
IMU_SITE = "imu"
SEAT_SITE = "seat"
PASSENGER_SITE = "passenger_pelvis"
LIDAR_SITES = ("lidar_right", "lidar_left")
GOAL_BODY = "goal"
FLOOR_GEOM = "floor"

# Geom groups: scene geoms (stairs, floor, walls) are the only ones LiDAR sees.
SCENE_GEOM_GROUP = 0

# Mass of the robot without passenger (kg): trunk 30, legs 4 x 5, LiDARs 4,
# chair 10.
ROBOT_MASS = 64.0
PASSENGER_MASS_MODEL = 57.0  # kg, the mass written in the MJCF.
