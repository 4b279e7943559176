/* Descriptions of the return codes of ssc_step (ssc.h). */
#include "ssc.h"

const char *ssc_error_text(int code) {
    switch (code) {
    case SSC_OK: return "ok";
    case SSC_ERR_READING: return "encoder readings not finite, or no platform position from them";
    case SSC_ERR_REACH: return "a position out of reach of an arm";
    case SSC_ERR_SERIES: return "the linearized model beyond the radius of the closed-form prediction";
    case SSC_ERR_RANK: return "the criterion's stacked system possibly rank deficient";
    case SSC_ERR_QP: return "the bounded criterion has no optimum";
    case SSC_ERR_NONFINITE: return "non-finite drive forces";
    default: return "unknown return code";
    }
}
