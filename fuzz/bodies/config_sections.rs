//! The onboard configuration's stage sections on arbitrary text: `[sensor]`, `[ingest]`,
//! `[lio]`, `[panorama]`, `[uncertainty]` and `[controller]` parsed as `config/onboard.toml`
//! is, then validated as each stage validates them at start. (`[supervisor]`, `[[services]]`
//! and `[sim]` are types of the `aeos` binary, which a fuzz target cannot link.)

pub fn run(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(table) = text.parse::<toml::Table>() else {
        return;
    };
    let section = |name: &str| table.get(name).cloned();
    let sensor = section("sensor")
        .and_then(|v| v.try_into::<aeos_types::SensorSettings>().ok())
        .and_then(|s| s.to_model().ok())
        .unwrap_or_else(aeos_types::SensorModel::mid360_tilted);
    if let Some(Ok(c)) = section("ingest").map(|v| v.try_into::<aeos_ingest::IngestConfig>()) {
        let _ = c.validate();
    }
    if let Some(Ok(c)) = section("lio").map(|v| v.try_into::<aeos_lio::settings::LioSettings>()) {
        let _ = c.to_config(&sensor);
    }
    if let Some(Ok(c)) = section("panorama").map(|v| v.try_into::<aeos_panorama::PanoramaConfig>())
    {
        let _ = c.validate();
    }
    if let Some(Ok(c)) =
        section("uncertainty").map(|v| v.try_into::<aeos_uncertainty::UncertaintyConfig>())
    {
        let _ = c.validate();
    }
    if let Some(Ok(c)) =
        section("controller").map(|v| v.try_into::<aeos_controller::ControllerConfig>())
    {
        let _ = c.problem();
    }
}
