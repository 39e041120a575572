"""cspace-geodesic: learn geodesic distances in free spaces with a Soner-PINN, and plan with them.

A 2D example::

    import numpy as np
    import cspace_geodesic as cg

    domain = cg.load_domain("non_convex")
    run = cg.train_polygon(domain, goal=np.array([-0.5, 0.5]), data_size=10, noise=0.0,
                           config=cg.TrainConfig(seed=0))
    print(run.metrics)
    d, grad = run.field(np.array([[0.5, 0.5]]))
"""

from .banked_domain import BankedDomain as BankedDomain
from .comparison import CompareConfig as CompareConfig
from .comparison import compare as compare
from .config import TrainConfig as TrainConfig
from .config import load_train_config as load_train_config
from .cspace_domain import CSpaceDomain as CSpaceDomain
from .data import Dataset as Dataset
from .data import add_noise as add_noise
from .data import sample_dataset as sample_dataset
from .data_source import FixedData as FixedData
from .data_source import FreshExactData as FreshExactData
from .domain import Domain as Domain
from .domain_loading import load_domain as load_domain
from .errors import InputError as InputError
from .exact_reference import ExactPolygonReference as ExactPolygonReference
from .field import Field as Field
from .fmm_reference import fmm_distance as fmm_distance
from .metrics import Metrics as Metrics
from .metrics import evaluate as evaluate
from .metrics import evaluation_set as evaluation_set
from .model import GeodesicModel as GeodesicModel
from .ompl_data import PathDataConfig as PathDataConfig
from .ompl_data import ompl_path_data as ompl_path_data
from .ompl_planner import OmplConfig as OmplConfig
from .ompl_planner import OmplPlanner as OmplPlanner
from .ompl_planner import OmplResult as OmplResult
from .planner import NeuralPlanner as NeuralPlanner
from .planner import PlannerConfig as PlannerConfig
from .planner import PlanResult as PlanResult
from .polygon_domain import PolygonDomain as PolygonDomain
from .polygon_training import PolygonRun as PolygonRun
from .polygon_training import train_polygon as train_polygon
from .robot import Robot as Robot
from .robot_config import RobotConfig as RobotConfig
from .robot_config import load_robot_config as load_robot_config
from .robot_reference import robot_fmm_reference as robot_fmm_reference
from .robot_training import RobotTrainConfig as RobotTrainConfig
from .robot_training import load_robot_field as load_robot_field
from .robot_training import train_robot as train_robot
from .sample_bank import SampleBank as SampleBank
from .sample_bank import load_or_create_bank as load_or_create_bank
from .trainer import TrainResult as TrainResult
from .trainer import train_field as train_field

__version__ = "0.1.0"
