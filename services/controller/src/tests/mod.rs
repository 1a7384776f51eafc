mod compact;
mod controller;
mod cost_unc;
mod fixtures;
mod implicit;
mod mpc;
