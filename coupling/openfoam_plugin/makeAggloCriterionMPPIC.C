// Registers aggloCriterion for basicKinematicMPPICCloud (one cloud type per file: the registration macro declares a typedef).
#include "basicKinematicMPPICCloud.H"
#include "AggloCriterion.H"

makePatchInteractionModelType(AggloCriterion, basicKinematicMPPICCloud);
