//! Printing per-layer difference metrics (compare, diff) as a table or JSON.

use render::LayerMetrics;

pub fn to_json(metrics: &[LayerMetrics]) -> serde_json::Value {
    serde_json::Value::Array(
        metrics
            .iter()
            .map(|m| {
                serde_json::json!({
                    "layer": m.layer,
                    "mean": m.mean,
                    "rmse": m.rmse,
                    "rel_mse": m.rel_mse,
                    "max_abs": m.max_abs,
                })
            })
            .collect(),
    )
}

pub fn print(metrics: &[LayerMetrics], json: bool) {
    if json {
        println!("{}", to_json(metrics));
        return;
    }
    println!(
        "{:<20} {:>36} {:>12} {:>12} {:>12}",
        "layer", "mean (r, g, b)", "RMSE", "relMSE", "max |diff|"
    );
    for m in metrics {
        let layer = if m.layer.is_empty() {
            "(beauty)"
        } else {
            &m.layer
        };
        let mean = m
            .mean
            .iter()
            .map(|v| format!("{v:.6}"))
            .collect::<Vec<_>>()
            .join(", ");
        println!(
            "{:<20} {:>36} {:>12.6} {:>12.6} {:>12.6}",
            layer, mean, m.rmse, m.rel_mse, m.max_abs
        );
    }
}
