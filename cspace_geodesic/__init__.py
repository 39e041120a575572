"""cspace-geodesic: learn geodesic distances in free spaces with a Soner-PINN, and plan with them.

The stages, in the order data flows (each imports only the ones before it)::

    core → robot → domains → reference, samples → data → field → training
         → planning → evaluation → viz → cli

A 2D example::

    import numpy as np
    import cspace_geodesic as cg

    domain = cg.load_domain("non_convex")
    run = cg.train_polygon(domain, goal=np.array([-0.5, 0.5]), data_size=10, noise=0.0,
                           config=cg.TrainConfig(seed=0))
    print(run.metrics)
    d, grad = run.field(np.array([[0.5, 0.5]]))

Names are imported on first use: ``import cspace_geodesic`` loads neither torch nor OMPL, FCL
or pytorch-kinematics.
"""

from cspace_geodesic.core.lazy import lazy_exports

__version__ = "0.1.0"

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    # core
    "InputError": "core.errors",
    # robot
    "Robot": "robot.arm",
    "RobotDescription": "robot.description",
    "load_robot_description": "robot.description",
    # domains
    "Domain": "domains.base",
    "PolygonDomain": "domains.polygon",
    "CSpaceDomain": "domains.cspace",
    "load_domain": "domains.loading",
    "certify_segments": "domains.certification",
    "check_endpoint": "domains.endpoints",
    # samples
    "SampleBank": "samples.bank",
    "load_or_create_bank": "samples.bank",
    "BankedDomain": "samples.banked_domain",
    # reference
    "ExactPolygonReference": "reference.exact_polygon",
    "fmm_distance": "reference.fmm",
    "robot_fmm_reference": "reference.robot_fmm",
    "OmplConfig": "reference.ompl",
    "OmplPlanner": "reference.ompl",
    "OmplResult": "reference.ompl",
    # data
    "Dataset": "data.dataset",
    "add_noise": "data.dataset",
    "sample_dataset": "data.dataset",
    "FixedData": "data.sources",
    "FreshExactData": "data.sources",
    "PathDataConfig": "data.goal_paths",
    "ompl_path_data": "data.goal_paths",
    # field
    "GeodesicModel": "field.model",
    "TrainConfig": "field.config",
    "load_train_config": "field.config",
    "Field": "field.field",
    "Metrics": "field.metrics",
    "evaluate": "field.metrics",
    "evaluation_set": "field.metrics",
    "DataFit": "field.data_fit",
    "FitReport": "field.data_fit",
    # training
    "TrainResult": "training.trainer",
    "train_field": "training.trainer",
    "PolygonRun": "training.polygon",
    "train_polygon": "training.polygon",
    "RobotDataConfig": "training.robot",
    "ROBOT_TRAIN_CONFIG": "training.robot",
    "load_robot_field": "training.robot",
    "train_robot": "training.robot",
    # planning
    "DescentConfig": "planning.results",
    "NeuralPlanner": "planning.planner",
    "PlanResult": "planning.results",
    # evaluation
    "CompareConfig": "evaluation.comparison",
    "compare": "evaluation.comparison",
})
