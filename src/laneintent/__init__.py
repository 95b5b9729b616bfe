"""laneintent: lane-change intention prediction on highway trajectories.

Reproduction and successor of Westny, Frisk, Olofsson, "Vehicle Behavior Prediction and
Generalization Using Imbalanced Learning Techniques", ITSC 2021.
"""

__version__ = "0.1.0"
