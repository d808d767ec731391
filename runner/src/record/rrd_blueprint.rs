//! The blueprint embedded in a `.rrd` recording: time-series views grouped by instance and
//! unit, a 2D view per animation, the time panel on `sim_time`.

use rerun::blueprint::components::{PanelState, PlayState};
use rerun::blueprint::{
    Blueprint, BlueprintActivation, BlueprintPanel, ContainerLike, Grid, Horizontal,
    SelectionPanel, Spatial2DView, TimePanel, TimeSeriesView, Vertical,
};
use rerun::{EntityPath, RecordingStream};

use super::Signal;
use super::animation::CartTrack;
use super::rrd::{TIMELINE, entity};

/// The layout (see [`layout`]): time-series views (see [`series_views`]) and a 2D view per
/// animation.
pub(super) fn blueprint(signals: &[Signal], carts: &[CartTrack]) -> Blueprint {
    let series: Vec<ContainerLike> = series_views(signals)
        .into_iter()
        .map(|view| {
            TimeSeriesView::new(view.name)
                .with_origin(view.origin)
                .with_contents(view.contents)
                .into()
        })
        .collect();
    let animations: Vec<ContainerLike> = carts
        .iter()
        .map(|cart| {
            Spatial2DView::new(animation_title(&cart.root))
                .with_origin(cart.root.clone())
                .into()
        })
        .collect();
    layout(series, animations)
}

/// Sends `blueprint` as the recording's layout, active and the default.
pub(super) fn send_layout(
    rec: &RecordingStream,
    blueprint: Blueprint,
) -> rerun::RecordingStreamResult<()> {
    blueprint.send(
        rec,
        BlueprintActivation {
            make_active: true,
            make_default: true,
        },
    )
}

/// `<instance> animation`: the title of the 2D view of the animation at `root`.
pub(super) fn animation_title(root: &EntityPath) -> String {
    root.iter()
        .next()
        .map_or_else(String::new, |p| format!("{} animation", p.unescaped_str()))
}

/// The layout of a recording: the time-series views in a grid, and the 2D views of the
/// animations to the right of them; the time panel on `sim_time`. The 2D views fit their
/// contents, which the rail (spanning the cart's travel) keeps sensible.
pub(super) fn layout(series: Vec<ContainerLike>, animations: Vec<ContainerLike>) -> Blueprint {
    let series: ContainerLike = match series.len() {
        0..=2 => Vertical::new(series).into(),
        _ => Grid::new(series).into(),
    };
    let root: ContainerLike = if animations.is_empty() {
        series
    } else {
        Horizontal::new([series, Vertical::new(animations).into()])
            .with_column_shares([0.55, 0.45])
            .into()
    };
    // Following: a recording opens at its end (the whole curves, the final pose); the side
    // panels start collapsed so that the views get the width.
    Blueprint::new(root)
        .with_time_panel(
            TimePanel::new()
                .with_timeline(TIMELINE)
                .with_play_state(PlayState::Following),
        )
        .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed))
}

/// A time-series view of the blueprint: its title, origin and contents (query expressions).
#[derive(Debug, Clone, PartialEq)]
pub(super) struct SeriesView {
    pub(super) name: String,
    pub(super) origin: EntityPath,
    pub(super) contents: Vec<String>,
}

/// Most views in the default layout before it falls back to one view per instance.
pub(super) const MAX_SERIES_VIEWS: usize = 12;

/// One view per instance and unit, so that every curve gets a scale of its own (an angle in rad
/// next to an energy in J stays readable): titled `instance [unit]`, or `instance` when the
/// instance has signals of one unit only. Beyond [`MAX_SERIES_VIEWS`] views, one view per
/// instance (its signals, without its animation).
pub(super) fn series_views(signals: &[Signal]) -> Vec<SeriesView> {
    let mut groups: Vec<(&str, Option<&str>, Vec<usize>)> = Vec::new();
    for (i, s) in signals.iter().enumerate() {
        let unit = s.unit.as_deref().filter(|u| !u.is_empty());
        match groups
            .iter_mut()
            .find(|(instance, u, _)| *instance == s.instance && *u == unit)
        {
            Some(group) => group.2.push(i),
            None => groups.push((&s.instance, unit, vec![i])),
        }
    }
    let mut instances: Vec<&str> = Vec::new();
    for (instance, _, _) in &groups {
        if !instances.contains(instance) {
            instances.push(instance);
        }
    }
    if groups.len() > MAX_SERIES_VIEWS {
        return instances
            .iter()
            .map(|instance| SeriesView {
                name: instance.to_string(),
                origin: entity(&[instance]),
                contents: vec!["+ $origin/**".into(), "- $origin/animation/**".into()],
            })
            .collect();
    }
    groups
        .iter()
        .map(|(instance, unit, members)| {
            let alone = groups.iter().filter(|g| g.0 == *instance).count() == 1;
            let name = match unit {
                Some(unit) if !alone => format!("{instance} [{unit}]"),
                _ => instance.to_string(),
            };
            SeriesView {
                name,
                origin: entity(&[instance]),
                contents: members
                    .iter()
                    .map(|&i| {
                        format!(
                            "+ {}",
                            entity(&[&signals[i].instance, &signals[i].variable])
                        )
                    })
                    .collect(),
            }
        })
        .collect()
}
