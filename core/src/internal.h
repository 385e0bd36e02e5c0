/* internal.h: functions shared between the core's translation units. */
#ifndef DAMPERLAB_INTERNAL_H
#define DAMPERLAB_INTERNAL_H
#include "damperlab/damperlab.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

double dl_spec_volume(const dl_params *P, const dl_oil *o, double p);
double dl_potential(const dl_params *P, const dl_oil *o, double p);
double dl_node_pressure(const dl_params *P, const dl_oil *o, int i, double m, double x,
                        double *rho, double *dp_dm, double *dp_dx, double *Vgas);
void dl_oil_at(const dl_params *P, double T, dl_oil *o);
double dl_node_mass_at(const dl_params *P, int i, double p, double x);
double dl_elem_flow(const dl_params *P, const dl_oil *o, const dl_elem *e, double dp, double rb, double v,
                    double *dm_ddp, double *dm_drho, double *dm_dv, double *lift,
                    double *F_gap);
int dl_model_eval(const dl_params *P, double x, double v, double a, const double *y,
                  double *ydot, dl_point *out, double *J, double *fx, double *fv,
                  double *dpdm_out);
int dl_model_eval_np(const dl_params *P, double x, double v, double a, const double *y,
                     double *ydot, dl_point *out, double *J, double *fx, double *fv,
                     double *dpdm_out);
#endif
