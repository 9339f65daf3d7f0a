// Registers aggloCriterion for basicKinematicCollidingCloud (one cloud type per file: the registration macro declares a typedef).
#include "basicKinematicCollidingCloud.H"
#include "AggloCriterion.H"

makePatchInteractionModelType(AggloCriterion, basicKinematicCollidingCloud);
