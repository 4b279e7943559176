/* The robot model (2)-(6) in closed form as the compiled kernels hold it: the Model type's object
 * around the plain-C model of _closed_form.h (its constants, its terms at a platform position and
 * the inverse kinematics).
 * Included by the model's sliding_star/model/_kernels.c (the Model type) and by the controllers'
 * controllers/c/_kernels.c (the GPC step evaluates the model in C). */
#include "_closed_form.h"

/* ================================================================================= Model */
typedef struct {
    PyObject_HEAD
    ModelConst c; /* the legs, the platform's inertia and weight, gravity */
} ModelObject;

/* The model terms at y = (x, z): 0, or 1 + the index of the leg that cannot reach (x, z). */
static int evaluate_terms(const ModelObject *mo, double x, double z, Terms *t) {
    return model_terms(&mo->c, x, z, t);
}

/* Drive positions q = a + sqrt(L^2 - b^2) (inverse kinematics): 0, or 1 + the leg out of reach. */
static int inverse_kinematics(const ModelObject *mo, double x, double z, double q[3]) {
    return model_inverse_kinematics(&mo->c, x, z, q);
}

