//! Second XML pass: the `flexstage` extension elements. Every error carries the position of
//! the element or attribute at fault.

use super::{
    ActuatorParams, FLEXSTAGE_NS, Flexure, Located, LoopClosure, StageError, iso_from_xyz_rpy,
};
use roxmltree::Node;
use std::collections::HashMap;

#[derive(Default)]
pub(super) struct JointExt {
    pub flexure: Option<Flexure>,
    pub actuator: Option<ActuatorParams>,
}

pub(super) struct Extensions<'a, 'i> {
    pub stage: (String, String),
    /// The `<flexstage:stage>` element, for positions.
    pub stage_node: Node<'a, 'i>,
    pub loops: Vec<LoopClosure>,
    /// The `<flexstage:loop_closure>` element of each of `loops`, for positions.
    pub loop_nodes: Vec<Node<'a, 'i>>,
    pub joints: HashMap<&'a str, JointExt>,
}

fn is_ext(n: &Node) -> bool {
    n.is_element() && n.tag_name().namespace() == Some(FLEXSTAGE_NS)
}

fn attr<'a>(n: &Node<'a, '_>, el: &str, a: &str) -> Result<&'a str, Located> {
    n.attribute(a).ok_or_else(|| {
        StageError::MissingAttribute {
            element: el.to_string(),
            attribute: a.to_string(),
        }
        .at(n)
    })
}

fn bad(n: &Node, el: &str, a: &str, raw: &str, reason: &str) -> Located {
    StageError::BadAttribute {
        element: el.to_string(),
        attribute: a.to_string(),
        value: raw.to_string(),
        reason: reason.to_string(),
    }
    .at_attr(n, a)
}

/// Attribute `a` of `n` as a finite number.
fn num(n: &Node, el: &str, a: &str) -> Result<f64, Located> {
    let raw = attr(n, el, a)?;
    let v: f64 = raw
        .trim()
        .parse()
        .map_err(|_| bad(n, el, a, raw, "not a number"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(bad(n, el, a, raw, "not finite"))
    }
}

fn positive(n: &Node, el: &str, a: &str) -> Result<f64, Located> {
    let v = num(n, el, a)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(bad(n, el, a, attr(n, el, a)?, "must be > 0"))
    }
}

fn triple(n: &Node, el: &str, a: &str) -> Result<[f64; 3], Located> {
    let Some(raw) = n.attribute(a) else {
        return Ok([0.0; 3]);
    };
    let parts: Vec<&str> = raw.split_whitespace().collect();
    if parts.len() != 3 {
        return Err(bad(n, el, a, raw, "expected three numbers"));
    }
    let mut out = [0.0; 3];
    for (o, p) in out.iter_mut().zip(parts) {
        *o = p
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite())
            .ok_or_else(|| bad(n, el, a, raw, "expected three finite numbers"))?;
    }
    Ok(out)
}

/// An element of the flexstage namespace that this loader does not know, at `n`.
fn unknown_extension(name: &str, n: &Node) -> Located {
    StageError::UnknownExtension {
        element: name.to_string(),
    }
    .at(n)
}

/// Reads every extension element of the URDF document `doc`.
pub(super) fn read<'a, 'i>(
    doc: &'a roxmltree::Document<'i>,
) -> Result<Extensions<'a, 'i>, Located> {
    let robot = doc.root_element();
    let mut stages = Vec::new();
    let mut loops = Vec::new();
    let mut loop_nodes = Vec::new();
    for n in robot.children().filter(is_ext) {
        match n.tag_name().name() {
            "stage" => stages.push((stage_links(&n)?, n)),
            "loop_closure" => {
                loops.push(loop_closure(&n)?);
                loop_nodes.push(n);
            }
            other => return Err(unknown_extension(other, &n)),
        }
    }
    let joints = joint_extensions(robot)?;
    let (stage, stage_node) = the_one_stage(stages, &robot)?;
    Ok(Extensions {
        stage,
        stage_node,
        loops,
        loop_nodes,
        joints,
    })
}

/// `(platform, tool)` of a `<flexstage:stage>` element.
fn stage_links(n: &Node) -> Result<(String, String), Located> {
    let el = "flexstage:stage";
    Ok((
        attr(n, el, "platform")?.to_string(),
        attr(n, el, "tool")?.to_string(),
    ))
}

/// The one `<flexstage:stage>` element of the `robot` element, refused when there are none or
/// several (at the second one).
fn the_one_stage<'a, 'i>(
    mut stages: Vec<((String, String), Node<'a, 'i>)>,
    robot: &Node,
) -> Result<((String, String), Node<'a, 'i>), Located> {
    if stages.len() != 1 {
        let e = StageError::StageElement {
            found: stages.len(),
        };
        return Err(match stages.get(1) {
            Some((_, second)) => e.at(second),
            None => e.at(robot),
        });
    }
    Ok(stages.remove(0))
}

/// A `<flexstage:loop_closure joint link>` element with its `<origin xyz rpy>` child.
fn loop_closure(n: &Node) -> Result<LoopClosure, Located> {
    let el = "flexstage:loop_closure";
    let joint = attr(n, el, "joint")?.to_string();
    let link = attr(n, el, "link")?.to_string();
    let origin = n
        .children()
        .find(|c| c.is_element() && c.tag_name().name() == "origin");
    let el_o = format!("origin of loop_closure `{joint}`");
    let origin = match origin {
        Some(o) => iso_from_xyz_rpy(triple(&o, &el_o, "xyz")?, triple(&o, &el_o, "rpy")?),
        None => {
            return Err(StageError::MissingAttribute {
                element: format!("flexstage:loop_closure joint=\"{joint}\""),
                attribute: "<origin> child".into(),
            }
            .at(n));
        }
    };
    Ok(LoopClosure {
        joint,
        link,
        origin,
    })
}

/// The extension elements inside each `<joint>` of `robot`, by joint name (a joint without
/// any has no entry).
fn joint_extensions<'a>(robot: Node<'a, '_>) -> Result<HashMap<&'a str, JointExt>, Located> {
    let mut joints: HashMap<&'a str, JointExt> = HashMap::new();
    for j in robot
        .children()
        .filter(|c| c.is_element() && c.tag_name().name() == "joint")
    {
        let Some(name) = j.attribute("name") else {
            continue;
        };
        for n in j.children().filter(is_ext) {
            let entry = joints.entry(name).or_default();
            match n.tag_name().name() {
                "flexure" => entry.flexure = Some(flexure(&n, name)?),
                "actuator" => entry.actuator = Some(actuator(&n, name)?),
                other => return Err(unknown_extension(other, &n)),
            }
        }
    }
    Ok(joints)
}

/// A `<flexstage:flexure stiffness damping>` element of joint `joint`: stiffness > 0,
/// damping >= 0 (0 when not given).
fn flexure(n: &Node, joint: &str) -> Result<Flexure, Located> {
    let el = format!("flexstage:flexure (joint `{joint}`)");
    let stiffness = positive(n, &el, "stiffness")?;
    let damping = if n.has_attribute("damping") {
        let d = num(n, &el, "damping")?;
        if d < 0.0 {
            return Err(bad(
                n,
                &el,
                "damping",
                attr(n, &el, "damping")?,
                "must be >= 0",
            ));
        }
        d
    } else {
        0.0
    };
    Ok(Flexure { stiffness, damping })
}

/// A `<flexstage:actuator>` element of joint `joint`: the PEA drive constants, with the
/// voltage range checked.
fn actuator(n: &Node, joint: &str) -> Result<ActuatorParams, Located> {
    let el = format!("flexstage:actuator (joint `{joint}`)");
    let p = ActuatorParams {
        rest_extension_m: num(n, &el, "rest_extension_m")?,
        max_acceleration_m_per_s2: positive(n, &el, "max_acceleration_m_per_s2")?,
        k_v_per_m: positive(n, &el, "k_v_per_m")?,
        b_v_s_per_m: num(n, &el, "b_v_s_per_m")?,
        m_v_s2_per_m: num(n, &el, "m_v_s2_per_m")?,
        voltage_min_v: num(n, &el, "voltage_min_v")?,
        voltage_max_v: num(n, &el, "voltage_max_v")?,
    };
    if p.voltage_max_v <= p.voltage_min_v {
        return Err(bad(
            n,
            &el,
            "voltage_max_v",
            attr(n, &el, "voltage_max_v")?,
            &format!("must exceed voltage_min_v = {}", p.voltage_min_v),
        ));
    }
    Ok(p)
}
