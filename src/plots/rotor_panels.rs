//! The two panels of a rotor figure: the angle wrapped to one turn above, the speed below,
//! over the same time axis, labelled with units.

use std::f64::consts::TAU;
use std::ops::Range;

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::{
    axis, decimals_for, fixed, short, ticks, Area, MapChart, Ticked, GRID, MARGIN, X_LABEL_AREA,
    Y_LABEL_AREA,
};

pub type AngleChart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, Ticked>>;

/// Splits `area` 45 / 55 and draws both panels' axes: time since the start in s over
/// `times`, the angle in rad at quarter turns, the speed in rad/s over `speeds`.
pub fn rotor_panels<'a, 'b>(
    top: &'a Area<'b>,
    bottom: &'a Area<'b>,
    times: Range<f64>,
    speeds: Range<f64>,
    angle_label: &str,
) -> anyhow::Result<(AngleChart<'a, 'b>, MapChart<'a, 'b>)> {
    let time_decimals = decimals_for(times.end - times.start);
    let speed_decimals = decimals_for(speeds.end - speeds.start);
    let mut angle = ChartBuilder::on(top)
        .margin(MARGIN)
        .x_label_area_size(36)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(times.clone(), Ticked::every(0.0, TAU, TAU / 4.0))?;
    angle
        .configure_mesh()
        .light_line_style(TRANSPARENT)
        .bold_line_style(GRID)
        .label_style(ticks())
        .axis_desc_style(axis())
        .y_desc(angle_label)
        .x_label_formatter(&|v| fixed(*v, time_decimals))
        .y_label_formatter(&|v| quarter_turns(*v))
        .draw()?;
    let mut speed = ChartBuilder::on(bottom)
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(times, speeds)?;
    speed
        .configure_mesh()
        .light_line_style(TRANSPARENT)
        .bold_line_style(GRID)
        .label_style(ticks())
        .axis_desc_style(axis())
        .x_desc("time since the start of the flight [s]")
        .y_desc("rotor speed [rad/s]")
        .x_label_formatter(&|v| fixed(*v, time_decimals))
        .y_label_formatter(&|v| fixed(*v, speed_decimals))
        .draw()?;
    Ok((angle, speed))
}

/// 0, pi/2, pi, 3pi/2, 2pi as text.
fn quarter_turns(v: f64) -> String {
    let quarters = (v / (TAU / 4.0)).round();
    if (v - quarters * TAU / 4.0).abs() > 1e-6 {
        return short(v);
    }
    match quarters as i64 {
        0 => "0".to_string(),
        1 => "\u{3c0}/2".to_string(),
        2 => "\u{3c0}".to_string(),
        q if q % 2 == 0 => format!("{}\u{3c0}", q / 2),
        q => format!("{q}\u{3c0}/2"),
    }
}
