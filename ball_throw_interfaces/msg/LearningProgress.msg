# One iteration of an episodic policy-search learner.

std_msgs/Header header
# Algorithm name, e.g. "em", "pg".
string algorithm
# Index of the independent trial this iteration belongs to (0 for a single run).
uint32 trial
# Iteration number, starting at 1.
uint32 iteration
# Total rollouts evaluated so far in this trial.
uint32 evaluations
# Average, lowest and highest return of this iteration's samples (of those whose
# rollouts did not fail; NaN when every one failed).
float64 mean_return
float64 min_return
float64 max_return
# Samples of this iteration whose rollouts failed or were stopped at a limit.
uint32 failures
# Mean of the search distribution after this iteration's update.
float64[] mean
# Square root of the diagonal of its covariance after the update.
float64[] std
# True when the learner's stopping rule has fired.
bool converged
