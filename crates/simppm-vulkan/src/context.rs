//! The Vulkan instance, the chosen device, its queue and allocator.
//!
//! Teardown order is explicit: every buffer and pipeline holds an
//! `Arc<Shared>`, so they are all gone before [`Shared`] drops, which waits
//! for the device, drops the allocator, then destroys the command pool, the
//! device, the debug messenger and the instance, in that order.

use crate::error::{vk_error, Error, Result};
use ash::vk;
use gpu_allocator::vulkan::{Allocator, AllocatorCreateDesc};
use gpu_allocator::AllocationSizes;
use std::ffi::{c_void, CStr};
use std::mem::ManuallyDrop;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

const VALIDATION_LAYER: &CStr = c"VK_LAYER_KHRONOS_validation";

/// What a device is, as `simppm devices` prints it.
#[derive(Clone, Debug, PartialEq)]
pub struct DeviceInfo {
    /// Index among the physical devices.
    pub index: usize,
    /// Device name.
    pub name: String,
    /// Discrete GPU, integrated GPU, CPU, ...
    pub device_type: String,
    /// Driver name and version string.
    pub driver: String,
    /// Subgroup size.
    pub subgroup_size: u32,
    /// Whether compute shaders support subgroup arithmetic.
    pub subgroup_arithmetic: bool,
    /// Size of the largest device-local heap, bytes.
    pub device_local_bytes: u64,
    /// Largest workgroup count per dimension.
    pub max_workgroup_count: [u32; 3],
    /// Largest storage buffer range per descriptor, bytes.
    pub max_storage_buffer_range: u32,
    /// Alignment of a storage-buffer binding's offset (bytes).
    pub min_storage_buffer_offset_alignment: u64,
    /// Nanoseconds per timestamp tick (0: no compute timestamps).
    pub timestamp_period_ns: f32,
    /// Whether it is a real GPU (discrete or integrated).
    pub is_gpu: bool,
    /// Whether shaders can reach buffers by device address (Vulkan 1.2
    /// `bufferDeviceAddress`; enabled when present): compaction past one
    /// storage binding writes its indices through one.
    pub buffer_device_address: bool,
}

/// Options for creating a [`Context`].
#[derive(Clone, Debug, Default)]
pub struct ContextOptions {
    /// Enable `VK_LAYER_KHRONOS_validation` (with synchronization
    /// validation) when installed; messages of warning level and above are
    /// collected ([`Context::take_validation_messages`]).
    pub validation: bool,
}

pub(crate) struct Shared {
    /// The loader; kept loaded for ever after a hang (see `Drop`).
    pub entry: ManuallyDrop<ash::Entry>,
    pub instance: ash::Instance,
    pub debug: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    pub device: ash::Device,
    pub queue: vk::Queue,
    pub command_pool: vk::CommandPool,
    pub allocator: ManuallyDrop<Mutex<Allocator>>,
    pub info: DeviceInfo,
    /// The validation messages; the messenger's callback writes them, so
    /// they too outlive a hang.
    pub messages: ManuallyDrop<Arc<Mutex<Vec<String>>>>,
    /// Held while recording and submitting: the command pool and queue need
    /// external synchronisation.
    pub submit_lock: Mutex<()>,
    /// How long a submission may run before the device counts as hung
    /// (nanoseconds).
    pub fence_timeout_ns: AtomicU64,
    /// Set when a submission outlived the timeout: its work may still be
    /// running, so nothing it might touch is freed from then on (buffers,
    /// the device and the instance are leaked) and every later submission
    /// fails at once.
    pub hung: AtomicBool,
    /// The fence of the submission that outlived the timeout.
    pub hung_fence: Mutex<Option<vk::Fence>>,
}

impl std::fmt::Debug for Shared {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Shared")
            .field("info", &self.info)
            .finish_non_exhaustive()
    }
}

impl Drop for Shared {
    fn drop(&mut self) {
        if self.hung.load(Ordering::Acquire) {
            // Work that outlived its fence may still use the device. Give it
            // a bounded while more (a CPU driver's slow work ends; its
            // threads must not run on while the process exits); if it does
            // not finish, everything is leaked: waiting could block for ever
            // and destroying it would be undefined.
            let fence = self.hung_fence.get_mut().ok().and_then(Option::take);
            // SAFETY: the fence belongs to this device and was submitted.
            let finished = fence
                .is_some_and(|f| unsafe { self.device.wait_for_fences(&[f], true, 10_000_000_000) }.is_ok());
            if !finished {
                // The loader and the messenger's messages stay too (the
                // ManuallyDrop fields): the running work may call into them.
                return;
            }
        }
        // SAFETY: the device is valid; waiting for idle has no other precondition.
        let _ = unsafe { self.device.device_wait_idle() };
        // SAFETY: dropped once, here, before the device it allocates from is destroyed.
        unsafe { ManuallyDrop::drop(&mut self.allocator) };
        // SAFETY: the pool was created from this device and no command buffer from it is pending.
        unsafe { self.device.destroy_command_pool(self.command_pool, None) };
        // SAFETY: every object created from the device holds an Arc to this and is gone.
        unsafe { self.device.destroy_device(None) };
        if let Some((utils, messenger)) = self.debug.take() {
            // SAFETY: the messenger was created from this instance and is destroyed once.
            unsafe { utils.destroy_debug_utils_messenger(messenger, None) };
        }
        // SAFETY: the device and messenger created from the instance are destroyed above.
        unsafe { self.instance.destroy_instance(None) };
        // SAFETY: the instance made from the loader is destroyed above, and
        // the messenger that writes the messages with it; each dropped once.
        unsafe {
            ManuallyDrop::drop(&mut self.entry);
        }
        // SAFETY: as above: the messenger is gone, nothing else holds a pointer to them.
        unsafe { ManuallyDrop::drop(&mut self.messages) };
    }
}

/// A device ready for compute.
#[derive(Debug, Clone)]
pub struct Context {
    pub(crate) shared: Arc<Shared>,
}

unsafe extern "system" fn debug_callback(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    _types: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user: *mut c_void,
) -> vk::Bool32 {
    if severity.intersects(
        vk::DebugUtilsMessageSeverityFlagsEXT::WARNING | vk::DebugUtilsMessageSeverityFlagsEXT::ERROR,
    ) && !data.is_null()
        && !user.is_null()
    {
        // SAFETY: the layer passes a valid callback-data struct for the duration of the call.
        let data = unsafe { &*data };
        let message = if data.p_message.is_null() {
            String::from("(no message)")
        } else {
            // SAFETY: p_message is a NUL-terminated string owned by the layer during the call.
            unsafe { CStr::from_ptr(data.p_message) }
                .to_string_lossy()
                .into_owned()
        };
        // SAFETY: `user` is the pointer to the Mutex kept alive by the Context's Arc.
        let sink = unsafe { &*(user as *const Mutex<Vec<String>>) };
        if let Ok(mut v) = sink.lock() {
            v.push(format!("{severity:?}: {message}"));
        }
    }
    vk::FALSE
}

fn load_entry() -> Result<ash::Entry> {
    // SAFETY: loading the system Vulkan loader runs its initialisers; no other precondition.
    unsafe { ash::Entry::load() }.map_err(|e| Error::NoLoader(e.to_string()))
}

fn create_instance(entry: &ash::Entry, validation: bool) -> Result<(ash::Instance, bool)> {
    // SAFETY: the entry is loaded; the call only reads loader state.
    let layers = unsafe { entry.enumerate_instance_layer_properties() }.unwrap_or_default();
    let has_validation = validation
        && layers
            .iter()
            .any(|l| l.layer_name_as_c_str().is_ok_and(|n| n == VALIDATION_LAYER));
    let app = vk::ApplicationInfo::default()
        .application_name(c"simppm")
        .api_version(vk::API_VERSION_1_2);
    let layer_names = [VALIDATION_LAYER.as_ptr()];
    let extension_names = [ash::ext::debug_utils::NAME.as_ptr()];
    let enables = [vk::ValidationFeatureEnableEXT::SYNCHRONIZATION_VALIDATION];
    let mut features = vk::ValidationFeaturesEXT::default().enabled_validation_features(&enables);
    let mut info = vk::InstanceCreateInfo::default().application_info(&app);
    if has_validation {
        info = info
            .enabled_layer_names(&layer_names)
            .enabled_extension_names(&extension_names)
            .push_next(&mut features);
    }
    // SAFETY: the create info and everything it points to live until the call returns.
    let instance = unsafe { entry.create_instance(&info, None) }.map_err(|e| match e {
        vk::Result::ERROR_INCOMPATIBLE_DRIVER => Error::NoDevice("no Vulkan 1.2 driver installed".into()),
        e => vk_error("vkCreateInstance")(e),
    })?;
    Ok((instance, has_validation))
}

fn describe(instance: &ash::Instance, index: usize, physical: vk::PhysicalDevice) -> DeviceInfo {
    let mut subgroup = vk::PhysicalDeviceSubgroupProperties::default();
    let mut driver = vk::PhysicalDeviceDriverProperties::default();
    let mut props2 = vk::PhysicalDeviceProperties2::default()
        .push_next(&mut subgroup)
        .push_next(&mut driver);
    // SAFETY: the physical device comes from this instance; the chain is valid for the call.
    unsafe { instance.get_physical_device_properties2(physical, &mut props2) };
    let props = props2.properties;
    let mut vulkan12 = vk::PhysicalDeviceVulkan12Features::default();
    let mut features2 = vk::PhysicalDeviceFeatures2::default().push_next(&mut vulkan12);
    if props.api_version >= vk::API_VERSION_1_2 {
        // SAFETY: the physical device comes from this instance and supports Vulkan 1.2; the chain is valid for the call.
        unsafe { instance.get_physical_device_features2(physical, &mut features2) };
    }
    let buffer_device_address = vulkan12.buffer_device_address == vk::TRUE;
    // SAFETY: the physical device comes from this instance.
    let memory = unsafe { instance.get_physical_device_memory_properties(physical) };
    let device_local_bytes = memory.memory_heaps[..memory.memory_heap_count as usize]
        .iter()
        .filter(|h| h.flags.contains(vk::MemoryHeapFlags::DEVICE_LOCAL))
        .map(|h| h.size)
        .max()
        .unwrap_or(0);
    let text = |s: Result<&CStr, _>| s.map(|c| c.to_string_lossy().into_owned()).unwrap_or_default();
    let device_type = match props.device_type {
        vk::PhysicalDeviceType::DISCRETE_GPU => "discrete GPU",
        vk::PhysicalDeviceType::INTEGRATED_GPU => "integrated GPU",
        vk::PhysicalDeviceType::VIRTUAL_GPU => "virtual GPU",
        vk::PhysicalDeviceType::CPU => "CPU",
        _ => "other",
    };
    DeviceInfo {
        index,
        name: text(props.device_name_as_c_str()),
        device_type: device_type.to_string(),
        driver: format!(
            "{} {}",
            text(driver.driver_name_as_c_str()),
            text(driver.driver_info_as_c_str())
        )
        .trim()
        .to_string(),
        subgroup_size: subgroup.subgroup_size,
        subgroup_arithmetic: subgroup.supported_stages.contains(vk::ShaderStageFlags::COMPUTE)
            && subgroup
                .supported_operations
                .contains(vk::SubgroupFeatureFlags::ARITHMETIC | vk::SubgroupFeatureFlags::BASIC),
        device_local_bytes,
        max_workgroup_count: props.limits.max_compute_work_group_count,
        max_storage_buffer_range: props.limits.max_storage_buffer_range,
        min_storage_buffer_offset_alignment: props.limits.min_storage_buffer_offset_alignment.max(1),
        timestamp_period_ns: if props.limits.timestamp_compute_and_graphics == vk::TRUE {
            props.limits.timestamp_period
        } else {
            0.0
        },
        is_gpu: matches!(
            props.device_type,
            vk::PhysicalDeviceType::DISCRETE_GPU | vk::PhysicalDeviceType::INTEGRATED_GPU
        ),
        buffer_device_address,
    }
}

fn compute_queue_family(instance: &ash::Instance, physical: vk::PhysicalDevice) -> Option<u32> {
    // SAFETY: the physical device comes from this instance.
    let families = unsafe { instance.get_physical_device_queue_family_properties(physical) };
    families
        .iter()
        .position(|f| f.queue_flags.contains(vk::QueueFlags::COMPUTE))
        .map(|i| i as u32)
}

/// Lists every physical device with compute support.
pub fn devices() -> Result<Vec<DeviceInfo>> {
    let entry = load_entry()?;
    let (instance, _) = create_instance(&entry, false)?;
    // SAFETY: the instance is valid.
    let list =
        unsafe { instance.enumerate_physical_devices() }.map_err(vk_error("vkEnumeratePhysicalDevices"));
    let out = list.map(|list| {
        list.iter()
            .enumerate()
            .filter(|(_, p)| compute_queue_family(&instance, **p).is_some())
            .map(|(i, p)| describe(&instance, i, *p))
            .collect()
    });
    // SAFETY: nothing else was created from the instance.
    unsafe { instance.destroy_instance(None) };
    out
}

/// Picks a device: `SIMPPM_VK_DEVICE` (an index or a name substring) when
/// set, else a discrete GPU, else an integrated one, else any (lavapipe).
fn choose(candidates: &[DeviceInfo], wanted: Option<&str>) -> Result<usize> {
    if let Some(w) = wanted.map(str::trim).filter(|w| !w.is_empty()) {
        let found = match w.parse::<usize>() {
            Ok(i) => candidates.iter().position(|d| d.index == i),
            Err(_) => candidates
                .iter()
                .position(|d| d.name.to_lowercase().contains(&w.to_lowercase())),
        };
        return found.ok_or_else(|| {
            Error::NoDevice(format!(
                "SIMPPM_VK_DEVICE={w} matches none of: {}",
                candidates
                    .iter()
                    .map(|d| format!("{} ({})", d.index, d.name))
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        });
    }
    let rank = |d: &DeviceInfo| match d.device_type.as_str() {
        "discrete GPU" => 0,
        "integrated GPU" => 1,
        "virtual GPU" => 2,
        _ => 3,
    };
    (0..candidates.len())
        .min_by_key(|&i| (rank(&candidates[i]), i))
        .ok_or_else(|| Error::NoDevice("no physical device with a compute queue".into()))
}

impl Context {
    /// Opens the chosen device: `SIMPPM_VK_DEVICE` (an index or a name substring), else a
    /// discrete GPU, then an integrated one, then any.
    pub fn new(options: &ContextOptions) -> Result<Self> {
        let entry = load_entry()?;
        let (instance, validation) = create_instance(&entry, options.validation)?;
        let messages = Arc::new(Mutex::new(Vec::new()));
        // From here on, `Partial` destroys what exists if a later step
        // fails (the messenger's creation included).
        let mut partial = Partial {
            instance: Some(instance),
            debug: None,
        };
        if validation {
            let utils = ash::ext::debug_utils::Instance::new(&entry, partial.instance());
            let info = vk::DebugUtilsMessengerCreateInfoEXT::default()
                .message_severity(
                    vk::DebugUtilsMessageSeverityFlagsEXT::WARNING
                        | vk::DebugUtilsMessageSeverityFlagsEXT::ERROR,
                )
                .message_type(
                    vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                        | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
                        | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE,
                )
                .pfn_user_callback(Some(debug_callback))
                .user_data(Arc::as_ptr(&messages) as *mut c_void);
            // SAFETY: the callback and its user data (kept alive by `messages`) outlive the messenger.
            let messenger = unsafe { utils.create_debug_utils_messenger(&info, None) }
                .map_err(vk_error("vkCreateDebugUtilsMessengerEXT"))?;
            partial.debug = Some((utils, messenger));
        }
        // SAFETY: the instance is valid.
        let physicals = unsafe { partial.instance().enumerate_physical_devices() }
            .map_err(vk_error("vkEnumeratePhysicalDevices"))?;
        let candidates: Vec<(DeviceInfo, vk::PhysicalDevice, u32)> = physicals
            .iter()
            .enumerate()
            .filter_map(|(i, p)| {
                compute_queue_family(partial.instance(), *p)
                    .map(|q| (describe(partial.instance(), i, *p), *p, q))
            })
            .collect();
        let infos: Vec<DeviceInfo> = candidates.iter().map(|c| c.0.clone()).collect();
        let wanted = std::env::var("SIMPPM_VK_DEVICE").ok();
        let chosen = choose(&infos, wanted.as_deref())?;
        let (info, physical, queue_family) = candidates[chosen].clone();
        if !info.subgroup_arithmetic {
            return Err(Error::NoDevice(format!(
                "{} lacks subgroup arithmetic in compute shaders, which the kernels need",
                info.name
            )));
        }
        let priorities = [1.0f32];
        let queues = [vk::DeviceQueueCreateInfo::default()
            .queue_family_index(queue_family)
            .queue_priorities(&priorities)];
        // Vulkan 1.2 features only where the device has them (a 1.1 device takes no such struct).
        let mut vulkan12 = vk::PhysicalDeviceVulkan12Features::default().buffer_device_address(true);
        let mut device_info = vk::DeviceCreateInfo::default().queue_create_infos(&queues);
        if info.buffer_device_address {
            device_info = device_info.push_next(&mut vulkan12);
        }
        // SAFETY: the physical device comes from this instance; the create info lives for the call.
        let device = unsafe { partial.instance().create_device(physical, &device_info, None) }
            .map_err(vk_error("vkCreateDevice"))?;
        // SAFETY: queue 0 of this family was requested at device creation.
        let queue = unsafe { device.get_device_queue(queue_family, 0) };
        let pool_info = vk::CommandPoolCreateInfo::default()
            .queue_family_index(queue_family)
            .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER);
        // SAFETY: the device is valid and the create info lives for the call.
        let command_pool = match unsafe { device.create_command_pool(&pool_info, None) } {
            Ok(p) => p,
            Err(e) => {
                // SAFETY: nothing was created from the device yet.
                unsafe { device.destroy_device(None) };
                return Err(vk_error("vkCreateCommandPool")(e));
            }
        };
        let allocator = Allocator::new(&AllocatorCreateDesc {
            instance: partial.instance().clone(),
            device: device.clone(),
            physical_device: physical,
            debug_settings: Default::default(),
            buffer_device_address: info.buffer_device_address,
            // Host-visible blocks of 256 MiB, not the default 64: on lavapipe every buffer is
            // host memory, and a 64 MiB level buffer in a personal block is mapped afresh and
            // page-faulted on every use (measured: it halves a 2^24 shader copy); in a shared
            // block it reuses touched pages.
            allocation_sizes: AllocationSizes::new(256 << 20, 256 << 20),
        });
        let allocator = match allocator {
            Ok(a) => a,
            Err(e) => {
                // SAFETY: the pool belongs to the device and holds no pending work.
                unsafe { device.destroy_command_pool(command_pool, None) };
                // SAFETY: nothing else was created from the device.
                unsafe { device.destroy_device(None) };
                return Err(Error::Allocation {
                    name: "allocator".into(),
                    message: e.to_string(),
                });
            }
        };
        let (instance, debug) = partial.release();
        Ok(Self {
            shared: Arc::new(Shared {
                entry: ManuallyDrop::new(entry),
                instance,
                debug,
                device,
                queue,
                command_pool,
                allocator: ManuallyDrop::new(Mutex::new(allocator)),
                info,
                messages: ManuallyDrop::new(messages),
                submit_lock: Mutex::new(()),
                fence_timeout_ns: AtomicU64::new(default_fence_timeout().as_nanos() as u64),
                hung: AtomicBool::new(false),
                hung_fence: Mutex::new(None),
            }),
        })
    }

    /// The device in use.
    pub fn info(&self) -> &DeviceInfo {
        &self.shared.info
    }

    /// How long one submission may run before [`Error::Hung`]
    /// (`SIMPPM_VK_TIMEOUT_S`, default 600 s, at start).
    pub fn set_fence_timeout(&self, timeout: Duration) {
        let ns = u64::try_from(timeout.as_nanos()).unwrap_or(u64::MAX);
        self.shared.fence_timeout_ns.store(ns, Ordering::Release);
    }

    /// Whether a submission outlived the fence timeout (the context is then
    /// unusable).
    pub fn is_hung(&self) -> bool {
        self.shared.hung.load(Ordering::Acquire)
    }

    /// Whether the validation layer is active.
    pub fn validation_enabled(&self) -> bool {
        self.shared.debug.is_some()
    }

    /// Validation messages (warning and above) since the last call.
    pub fn take_validation_messages(&self) -> Vec<String> {
        self.shared
            .messages
            .lock()
            .map(|mut m| std::mem::take(&mut *m))
            .unwrap_or_default()
    }
}

/// The fence timeout: `SIMPPM_VK_TIMEOUT_S` seconds when set to a positive
/// number, else 600 s (a level of the largest passes takes seconds on a CPU
/// driver; a real hang is minutes).
fn default_fence_timeout() -> Duration {
    std::env::var("SIMPPM_VK_TIMEOUT_S")
        .ok()
        .and_then(|v| v.trim().parse::<f64>().ok())
        .filter(|s| s.is_finite() && *s > 0.0)
        .map_or(Duration::from_secs(600), |s| Duration::from_secs_f64(s.min(1e9)))
}

/// The instance and messenger while device creation may still fail.
struct Partial {
    instance: Option<ash::Instance>,
    debug: Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
}

impl Partial {
    fn instance(&self) -> &ash::Instance {
        self.instance.as_ref().expect("instance present until released")
    }

    #[allow(clippy::type_complexity)]
    fn release(
        mut self,
    ) -> (
        ash::Instance,
        Option<(ash::ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    ) {
        let instance = self.instance.take().expect("instance present until released");
        (instance, self.debug.take())
    }
}

impl Drop for Partial {
    fn drop(&mut self) {
        if let Some((utils, messenger)) = self.debug.take() {
            // SAFETY: the messenger belongs to the instance and is destroyed once.
            unsafe { utils.destroy_debug_utils_messenger(messenger, None) };
        }
        if let Some(instance) = self.instance.take() {
            // SAFETY: no device was kept from this instance (creation failed).
            unsafe { instance.destroy_instance(None) };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dev(index: usize, name: &str, kind: &str) -> DeviceInfo {
        DeviceInfo {
            index,
            name: name.into(),
            device_type: kind.into(),
            driver: String::new(),
            subgroup_size: 32,
            subgroup_arithmetic: true,
            device_local_bytes: 0,
            max_workgroup_count: [65535; 3],
            max_storage_buffer_range: 1 << 27,
            min_storage_buffer_offset_alignment: 16,
            timestamp_period_ns: 1.0,
            is_gpu: kind.contains("GPU"),
            buffer_device_address: true,
        }
    }

    #[test]
    fn device_choice_prefers_real_gpus_and_honours_the_override() {
        let list = [
            dev(0, "llvmpipe (LLVM 15)", "CPU"),
            dev(1, "NVIDIA H100", "discrete GPU"),
        ];
        assert_eq!(choose(&list, None).ok(), Some(1));
        assert_eq!(choose(&list, Some("llvm")).ok(), Some(0));
        assert_eq!(choose(&list, Some("0")).ok(), Some(0));
        assert!(choose(&list, Some("radeon")).is_err());
        assert!(choose(&[], None).is_err());
    }
}
