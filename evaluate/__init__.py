"""evaluate/: MedErr and Acc_pi/6 in the paper's terms, tables, plots and prediction."""
