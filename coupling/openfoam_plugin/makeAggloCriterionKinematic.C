// Registers aggloCriterion for basicKinematicCloud (one cloud type per file: the registration macro declares a typedef).
#include "basicKinematicCloud.H"
#include "AggloCriterion.H"

makePatchInteractionModelType(AggloCriterion, basicKinematicCloud);
