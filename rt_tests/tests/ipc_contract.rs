//! The static service configuration is part of the contract: a peer with another deadline
//! (control period), contract version, payload layout or capacity cannot open the services.
//! Each case uses two separate iceoryx2 nodes, as two processes would.

use std::time::Duration;

use rt_tests::ipc::test_config;
use shared_types::transport::iceoryx2::prelude::*;
use shared_types::transport::iceoryx2::service::attribute::{AttributeKey, AttributeValue};
use shared_types::transport::iceoryx2::service::builder::event::{
    EventOpenError, EventOpenOrCreateError,
};
use shared_types::transport::iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use shared_types::transport::{IpcConfig, IpcNode, TransportError};
use shared_types::{
    ActuatorState, ServiceId, Verdict, CONTRACT_VERSION, CONTRACT_VERSION_ATTRIBUTE,
};

const PERIOD: Duration = Duration::from_millis(20);

/// Same type name as the real verdict, another layout.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("vgt::Verdict")]
#[repr(C)]
struct FakeVerdict {
    x: u64,
}

fn version(value: &str) -> AttributeSpecifier {
    AttributeSpecifier::new()
        .define(
            &AttributeKey::new(CONTRACT_VERSION_ATTRIBUTE.as_bytes()).unwrap(),
            &AttributeValue::new(value.as_bytes()).unwrap(),
        )
        .unwrap()
}

fn pubsub_open_error(e: TransportError) -> PublishSubscribeOpenError {
    match e {
        TransportError::PubSubService {
            source: PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(e),
            ..
        } => e,
        other => panic!("unexpected error: {other}"),
    }
}

#[test]
fn ipc_another_period_means_another_deadline_and_is_refused() {
    let a = test_config("period", PERIOD);
    let node_a = IpcNode::create(&a, "a").unwrap();
    let _publisher = node_a.publisher::<Verdict>().unwrap();

    let b = IpcConfig::new(*a.prefix(), PERIOD + Duration::from_millis(10)).unwrap();
    let node_b = IpcNode::create(&b, "b").unwrap();
    let err = node_b.subscriber::<Verdict>().unwrap_err();
    assert!(
        matches!(
            err,
            TransportError::EventService {
                source: EventOpenOrCreateError::EventOpenError(
                    EventOpenError::IncompatibleDeadline
                ),
                ..
            }
        ),
        "{err}"
    );
    // The same period opens fine.
    let node_c = IpcNode::create(&a, "c").unwrap();
    let sub = node_c.subscriber::<Verdict>().unwrap();
    assert_eq!(sub.deadline(), Some(2 * PERIOD));
}

#[test]
fn ipc_another_contract_version_is_refused() {
    let config = test_config("version", PERIOD);
    let other = IpcNode::create(&config, "other-version").unwrap();
    let name = config.service_name(ServiceId::ActuatorState);
    let _service = other
        .node()
        .service_builder(&ServiceName::new(&name).unwrap())
        .publish_subscribe::<ActuatorState>()
        .create_with_attributes(&version(&(CONTRACT_VERSION + 1).to_string()))
        .unwrap();
    let node = IpcNode::create(&config, "us").unwrap();
    let err = node.pubsub::<ActuatorState>().unwrap_err();
    assert_eq!(
        pubsub_open_error(err),
        PublishSubscribeOpenError::IncompatibleAttributes
    );
}

#[test]
fn ipc_another_layout_under_the_same_type_name_is_refused() {
    let config = test_config("layout", PERIOD);
    let other = IpcNode::create(&config, "other-layout").unwrap();
    let name = config.service_name(ServiceId::Verdict);
    let _service = other
        .node()
        .service_builder(&ServiceName::new(&name).unwrap())
        .publish_subscribe::<FakeVerdict>()
        .create_with_attributes(&version(&CONTRACT_VERSION.to_string()))
        .unwrap();
    let node = IpcNode::create(&config, "us").unwrap();
    let err = node.pubsub::<Verdict>().unwrap_err();
    assert_eq!(
        pubsub_open_error(err),
        PublishSubscribeOpenError::IncompatibleTypes
    );
}

#[test]
fn ipc_a_smaller_capacity_is_refused() {
    let config = test_config("capacity", PERIOD);
    let other = IpcNode::create(&config, "other-qos").unwrap();
    let name = config.service_name(ServiceId::ActuatorState);
    let _service = other
        .node()
        .service_builder(&ServiceName::new(&name).unwrap())
        .publish_subscribe::<ActuatorState>()
        .max_subscribers(2)
        .create_with_attributes(&version(&CONTRACT_VERSION.to_string()))
        .unwrap();
    let node = IpcNode::create(&config, "us").unwrap();
    let err = node.pubsub::<ActuatorState>().unwrap_err();
    assert_eq!(
        pubsub_open_error(err),
        PublishSubscribeOpenError::DoesNotSupportRequestedAmountOfSubscribers
    );
}

#[test]
fn ipc_an_invalid_payload_is_never_published() {
    let config = test_config("outgoing", PERIOD);
    let node = IpcNode::create(&config, "us").unwrap();
    let mut publisher = node.publisher::<ActuatorState>().unwrap();
    let subscriber = node.subscriber::<ActuatorState>().unwrap();
    let mut bad = ActuatorState::new(1, 0, 3);
    bad.lengths_m = [0.5; 48]; // beyond axis_count: must be zero
    let err = publisher.publish(&bad).unwrap_err();
    assert!(
        matches!(err, TransportError::InvalidOutgoing { .. }),
        "{err}"
    );
    assert_eq!(publisher.sequence(), 0);
    assert!(subscriber.receive().unwrap().is_none());
    let mut good = ActuatorState::new(1, 0, 3);
    good.lengths_m[..3].copy_from_slice(&[0.5, 0.5, 0.5]);
    let sent = publisher.publish(&good).unwrap();
    assert_eq!((sent.sequence, sent.subscribers), (1, 1));
    let got = subscriber.receive().unwrap().expect("a sample");
    assert_eq!(got.payload().header.sequence, 1);
    assert_eq!(got.payload().lengths(), &[0.5, 0.5, 0.5]);
}

#[test]
fn ipc_prefixes_keep_runs_apart() {
    let a = test_config("apart", PERIOD);
    let b = test_config("apart", PERIOD);
    assert_ne!(a.prefix(), b.prefix());
    let node_a = IpcNode::create(&a, "a").unwrap();
    let node_b = IpcNode::create(&b, "b").unwrap();
    let mut pub_a = node_a.publisher::<ActuatorState>().unwrap();
    let sub_b = node_b.subscriber::<ActuatorState>().unwrap();
    let sub_a = node_a.subscriber::<ActuatorState>().unwrap();
    let mut s = ActuatorState::new(1, 0, 3);
    s.lengths_m[..3].copy_from_slice(&[0.5, 0.5, 0.5]);
    assert_eq!(pub_a.publish(&s).unwrap().subscribers, 1);
    assert!(sub_b.receive().unwrap().is_none());
    assert!(sub_a.receive().unwrap().is_some());
}

#[test]
fn ipc_estop_and_control_reach_their_listeners() {
    use shared_types::{Control, ControlCommand};
    let config = test_config("estop", PERIOD);
    let tool = IpcNode::create(&config, "tool").unwrap();
    let proxy = IpcNode::create(&config, "proxy").unwrap();
    let supervisor = IpcNode::create(&config, "supervisor").unwrap();
    let proxy_estop = proxy.estop_listener().unwrap();
    let supervisor_estop = supervisor.estop_listener().unwrap();
    let control = supervisor.subscriber::<Control>().unwrap();
    assert_eq!(proxy_estop.deadline(), None);
    assert_eq!(control.deadline(), None);

    let waitset = proxy.waitset().unwrap();
    let guard = proxy_estop.attach_to(&waitset).unwrap();
    let notifier = tool.estop_notifier().unwrap();
    assert_eq!(notifier.trigger().unwrap(), 2);
    let mut woke = false;
    waitset
        .wait_and_process_once_with_timeout(
            |id| {
                woke |= id.has_event_from(&guard);
                CallbackProgression::Continue
            },
            Duration::from_secs(5),
        )
        .unwrap();
    assert!(woke, "the proxy's WaitSet did not wake on the e-stop");
    assert_eq!(proxy_estop.take_events().unwrap().emergency_stops, 1);
    assert_eq!(supervisor_estop.take_events().unwrap().emergency_stops, 1);

    // Any number of tools may publish requests (max_publishers 8); the latest wins.
    let mut resets = tool.publisher::<Control>().unwrap();
    let mut others = proxy.publisher::<Control>().unwrap();
    let mut third = supervisor.publisher::<Control>().unwrap();
    resets
        .publish(&Control::new(7, 0, ControlCommand::Reset, 1))
        .unwrap();
    others
        .publish(&Control::new(8, 0, ControlCommand::Shutdown, 2))
        .unwrap();
    third
        .publish(&Control::new(9, 0, ControlCommand::EmergencyStop, 3))
        .unwrap();
    let latest = control.receive_latest().unwrap().expect("a request");
    assert!(latest.header.step >= 7);
    assert!(control.stats().received == 3);
    assert!(control.take_events().unwrap().samples >= 3);
    assert!(control.receive_latest().unwrap().is_none());
}
